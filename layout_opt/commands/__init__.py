"""The subcommands of `mss-layout`, one module each with `register(subparsers)`.

A command's `register` adds its parser and sets `run(args, console) -> exit status`.
"""

from . import evaluate, optimise, urdf

COMMANDS = (evaluate, optimise, urdf)
