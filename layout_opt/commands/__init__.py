"""The subcommands of `mss-layout`, one module each with `register(subparsers)`.

A command's `register` adds its parser and sets `run(args, console) -> exit status`; a command
that catches Ctrl-C itself and exits on its own terms (the editor's server) also sets
`handles_ctrl_c=True`, so that the command line does not turn its clean stop into exit 130.
"""

from . import bench, check_path, compare, edit, evaluate, export, optimise, urdf

COMMANDS = (evaluate, optimise, export, compare, edit, urdf, bench, check_path)
