"""The `mss-layout` command line: one subcommand per job, bad input refused in one line.

Every command validates all of its input before it creates or writes anything. Errors that are
the user's (`mss.errors.MssError`) and those of the machine (`OSError`: a full disk, a folder
that cannot be written) print one line and exit 2; `--debug` shows the traceback. Ctrl-C at any
moment, the imports included, exits 130 without a traceback.
Output lines are never wrapped by the program (a log file keeps each message on one line); with
`--json` a command prints its result as one JSON object on stdout and everything else on stderr.
"""

import argparse
import contextlib
import json
import os
import signal
import sys
import warnings

LOG_WIDTH = 1000  # characters: the console's width when it writes to a file or a pipe
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130
DESCRIPTION = __doc__.splitlines()[0]


class _Parser(argparse.ArgumentParser):
    """Refuses a bad argument in one line, as every other refusal (argparse prints its usage first)."""

    def error(self, message):
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    from . import __version__
    from .commands import COMMANDS

    parser = _Parser(prog="mss-layout", description=DESCRIPTION)
    parser.add_argument("--debug", action="store_true", help="show tracebacks of refused input")
    parser.add_argument("--version", action="version", version=f"mss-layout {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for command in COMMANDS:
        command.register(sub)
    return parser


def _show_warnings(command: str) -> None:
    """Print warnings of mss (legal but suspicious input) as one line each on stderr."""

    def show(message, category, filename, lineno, file=None, line=None):
        print(f"mss-layout {command}: warning: {message}", file=sys.stderr)

    warnings.showwarning = show


class _Interrupts:
    """Ctrl-C from main's first line on. Until the command runs (parsing, nothing written yet) it
    ends the process at once with the one line: a KeyboardInterrupt raised there could land in an
    import's callback, where Python prints it as "Exception ignored" and carries on. While the
    command runs it raises KeyboardInterrupt as usual (the command stops cleanly and says how to
    resume) and is also noted: some libraries (trimesh) catch BaseException around their optional
    imports and would swallow one that lands there; one raised in a callback is not printed."""

    def __init__(self, argv, program: bool):
        self.noticed, self.running, self.program = [], False, program
        words = [word for word in argv if not word.startswith("-")]
        self.command = words[0] if words else None
        self.as_json = "--json" in argv and self.command != "bench"  # bench's --json names a file

    def interrupt(self, signum, frame):
        self.noticed.append(signum)
        if self.running:
            raise KeyboardInterrupt
        status, result = _interrupted(self.command)
        if self.as_json:
            print(json.dumps({"command": self.command, "exit_status": status, **result}), flush=True)
        sys.stderr.flush()
        os._exit(status)

    def unraisable(self, unraisable):
        if not isinstance(unraisable.exc_value, KeyboardInterrupt):  # noted already: not a traceback
            sys.__unraisablehook__(unraisable)

    @contextlib.contextmanager
    def installed(self):
        if signal.getsignal(signal.SIGINT) is not signal.default_int_handler:  # e.g. ignored by the caller
            yield self
            return
        try:
            signal.signal(signal.SIGINT, self.interrupt)
        except ValueError:  # not the main thread: Python delivers Ctrl-C elsewhere
            yield self
            return
        hook, sys.unraisablehook = sys.unraisablehook, self.unraisable
        try:
            yield self
        finally:  # the program's own work is over: a Ctrl-C in Python's shutdown (pools joined) would kill it by signal 2
            signal.signal(signal.SIGINT, signal.SIG_IGN if self.program else signal.default_int_handler)
            sys.unraisablehook = hook


def main(argv=None) -> int:
    program = argv is None  # the command line itself, not a caller in Python (a test)
    with _Interrupts(sys.argv[1:] if program else [str(a) for a in argv], program).installed() as interrupts:
        status, command, as_json, result, handles_ctrl_c = _main(argv, interrupts)
    if interrupts.noticed and status != EXIT_INTERRUPTED and not handles_ctrl_c:  # a library swallowed it
        status, result = _interrupted(command)
    if as_json:
        print(json.dumps({"command": command, "exit_status": status, **result}), flush=True)
    return status


def _main(argv, interrupts: _Interrupts) -> tuple:
    """(exit status, command, --json, result, whether the command handles Ctrl-C itself)."""
    command, as_json, handles_ctrl_c = None, False, False
    try:
        from rich.console import Console

        from mss import MssError

        from .commands.outcome import Outcome

        args = build_parser().parse_args(argv)
        command = args.command
        as_json = getattr(args, "json", False) is True
        handles_ctrl_c = getattr(args, "handles_ctrl_c", False)  # e.g. a server, which Ctrl-C stops cleanly
        console = Console(stderr=as_json, soft_wrap=True)
        if not console.is_terminal:
            console.width = LOG_WIDTH  # rich would fit tables and titles to 80 columns, breaking lines mid-sentence
        _show_warnings(args.command)
        try:
            interrupts.running = True
            outcome = args.run(args, console)
        except (MssError, OSError) as error:
            if args.debug:
                raise
            if interrupts.noticed:  # a consequence of the Ctrl-C, not of the input
                raise KeyboardInterrupt from None
            print(f"mss-layout {command}: error: {_one_line(error)}", file=sys.stderr)
            outcome = Outcome(EXIT_BAD_INPUT, {"error": _one_line(error)})
        status, result = outcome if isinstance(outcome, tuple) else (outcome, {})
    except KeyboardInterrupt:
        status, result = _interrupted(command)
    except Exception:
        if not interrupts.noticed or "--debug" in (sys.argv if argv is None else argv):
            raise
        # A library swallowed the Ctrl-C in its import (scipy, half imported, then fails with a
        # NameError or an ImportError): the interrupt, not a bug, ended the command.
        status, result = _interrupted(command)
    return status, command, as_json, result, handles_ctrl_c


def _interrupted(command: str | None) -> tuple[int, dict]:
    """Say that the command was interrupted; its exit status and result."""
    print(f"mss-layout{' ' + command if command else ''}: interrupted", file=sys.stderr)
    return EXIT_INTERRUPTED, {"error": "interrupted"}


def _one_line(error: Exception) -> str:
    """An `MssError`'s message; for an `OSError` the file and the system's reason, and what to do."""
    if not isinstance(error, OSError):
        return str(error)
    where = f"{error.filename}: " if error.filename else ""
    reason = error.strerror or (str(error).splitlines() or [type(error).__name__])[0]
    return f"{where}{reason} (check the path, its permissions and the free disk space, then run the command again)"


if __name__ == "__main__":
    sys.exit(main())
