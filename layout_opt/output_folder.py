"""An output folder (`--out`) of evaluate, export or compare: new, empty, or an earlier output of
the same command (which it then replaces file by file).

Writing into any other folder would mix this program's files with someone else's (a run, another
command's output, a folder of meshes) and replace theirs of the same name.
"""

from pathlib import Path

from mss import check_creatable

from .errors import OutputFolderError


def check_output_folder(out, marker: str, what: str) -> bool:
    """Refuse `out` unless it can be made, is an empty folder, or holds `marker` (the file every
    output of `what` has); whether it holds an earlier output."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise OutputFolderError(f"--out: '{out}' exists and is not a folder; choose another path")
    check_creatable(out)  # names the file or read-only folder in the way
    if not out.is_dir() or not any(out.iterdir()):
        return False
    if not (out / marker).is_file():
        raise OutputFolderError(f"--out: '{out}' is not empty and holds no {what} ({marker}); choose a new or empty folder")
    return True
