"""The `mss-layout` command line: one subcommand per job, bad input refused in one line.

Every command validates all of its input before it creates or writes anything. Errors that are
the user's (`mss.errors.MssError`) print one line and exit 2; `--debug` shows the traceback.
Output lines are never wrapped by the program (a log file keeps each message on one line); with
`--json` a command prints its result as one JSON object on stdout and everything else on stderr.
"""

import argparse
import json
import sys
import warnings

from rich.console import Console

from mss.errors import MssError

from . import __version__
from .commands import COMMANDS
from .commands.outcome import Outcome

EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="mss-layout", description=__doc__.splitlines()[0])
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


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    as_json = getattr(args, "json", False) is True
    console = Console(stderr=as_json, soft_wrap=True)
    _show_warnings(args.command)
    try:
        outcome = args.run(args, console)
    except MssError as error:
        if args.debug:
            raise
        print(f"mss-layout {args.command}: error: {error}", file=sys.stderr)
        outcome = Outcome(EXIT_BAD_INPUT, {"error": str(error)})
    except KeyboardInterrupt:
        print(f"mss-layout {args.command}: interrupted", file=sys.stderr)
        outcome = Outcome(EXIT_INTERRUPTED, {"error": "interrupted"})
    status, result = outcome if isinstance(outcome, Outcome) else (outcome, {})
    if as_json:
        print(json.dumps({"command": args.command, "exit_status": status, **result}), flush=True)
    return status


if __name__ == "__main__":
    sys.exit(main())
