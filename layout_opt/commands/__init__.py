"""The subcommands of `mss-layout`, one module each with `register(subparsers)`.

A command's `register` adds its parser and sets `run(args, console) -> exit status`.
"""

from . import bench, check_path, compare, edit, evaluate, export, optimise, urdf

COMMANDS = (evaluate, optimise, export, compare, edit, urdf, bench, check_path)
