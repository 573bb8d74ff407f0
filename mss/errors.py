"""The exception hierarchy of mss: every refusal of bad input names the file, the key and a fix.

Commands catch `MssError` and print its one-line message; anything else is a bug and keeps its
traceback.
"""


class MssError(Exception):
    """Base of every error mss raises on purpose (bad input, not a bug)."""


class InputFileError(MssError):
    """An input file is unusable. The message is one line: file, key, problem, fix."""

    def __init__(self, file, key: str, problem: str, fix: str = ""):
        self.file, self.key, self.problem, self.fix = str(file), key, problem, fix
        where = f"{self.file}: {key}: " if key else f"{self.file}: "
        super().__init__(where + problem + (f" ({fix})" if fix else ""))


class SceneError(InputFileError):
    """A scene file, or a mesh it names, is unusable."""
