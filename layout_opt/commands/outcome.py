"""What a command's `run` returns when it has a result for `--json`: its exit status and the
result as a JSON-able mapping. `mss-layout COMMAND --json` prints that mapping, with
`command` and `exit_status`, as one object on stdout; the human-readable lines go to stderr."""

from typing import NamedTuple


class Outcome(NamedTuple):
    status: int
    result: dict


def add_json_flag(parser) -> None:
    parser.add_argument(
        "--json", action="store_true",
        help="print one JSON object with the result on stdout (the human-readable lines go to stderr)",
    )
