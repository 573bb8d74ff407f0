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
import signal
import sys
import threading
import warnings

LOG_WIDTH = 1000  # characters: the console's width when it writes to a file or a pipe
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130
DESCRIPTION = __doc__.splitlines()[0]


def build_parser() -> argparse.ArgumentParser:
    from . import __version__
    from .commands import COMMANDS

    parser = argparse.ArgumentParser(prog="mss-layout", description=DESCRIPTION)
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


@contextlib.contextmanager
def _noticed_interrupts():
    """Ctrl-C raises KeyboardInterrupt as usual and is also noted: some libraries (trimesh) catch
    BaseException around their optional imports and would swallow one that lands there."""
    noticed = []
    if threading.current_thread() is not threading.main_thread() or signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        yield noticed
        return

    def interrupt(signum, frame):
        noticed.append(signum)
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, interrupt)
    try:
        yield noticed
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)


def main(argv=None) -> int:
    with _noticed_interrupts() as noticed:
        status, command, as_json, result, handles_ctrl_c = _main(argv)
    if noticed and status != EXIT_INTERRUPTED and not handles_ctrl_c:  # a library swallowed it
        status, result = _interrupted(command)
    if as_json:
        print(json.dumps({"command": command, "exit_status": status, **result}), flush=True)
    return status


def _main(argv) -> tuple:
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
            outcome = args.run(args, console)
        except (MssError, OSError) as error:
            if args.debug:
                raise
            print(f"mss-layout {command}: error: {_one_line(error)}", file=sys.stderr)
            outcome = Outcome(EXIT_BAD_INPUT, {"error": _one_line(error)})
        status, result = outcome if isinstance(outcome, tuple) else (outcome, {})
    except KeyboardInterrupt:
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
