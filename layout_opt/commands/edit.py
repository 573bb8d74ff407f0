"""`mss-layout edit`: the interactive layout editor in the browser (viser)."""

import socket
from pathlib import Path

from rich.console import Console

from ..errors import UsageError


def register(sub):
    p = sub.add_parser("edit", help="edit a layout in the browser: drag obstacles and pulleys, watch the maps and volumes follow")
    p.add_argument("source", type=Path, metavar="SCENE|RUN_DIR", help="a scene YAML file, or the --out folder of an optimise run (with --candidate)")
    p.add_argument("--experiment", type=Path, metavar="EXPERIMENT", help="draw its search bounds and check its constraints live (SCENE only; a run brings its own)")
    p.add_argument("--candidate", type=int, metavar="ID", help="with RUN_DIR: the candidate to open (default: the best)")
    p.add_argument("--host", default="127.0.0.1", help="address to serve on (default 127.0.0.1; 0.0.0.0 for every interface)")
    p.add_argument("--port", type=int, default=8080, help="port (default 8080; the next free one if taken)")
    p.set_defaults(run=run, handles_ctrl_c=True)  # Ctrl-C is how the server is stopped: exit 0


def run(args, console: Console) -> int:
    if not 0 <= args.port <= 65535:
        raise UsageError(f"--port: {args.port} is not a port number (0-65535)")
    try:  # viser would retry a host it cannot bind on port after port, for ever
        socket.create_server((args.host, 0)).close()
    except OSError as error:
        raise UsageError(f"--host: cannot serve on '{args.host}' ({error.strerror or error}); give an address of this machine, e.g. 127.0.0.1 or 0.0.0.0") from None
    if args.source.is_dir():
        scene, experiment, save_as = _open_candidate(args)
        original = None
    else:
        if args.candidate is not None:
            raise UsageError(f"--candidate: applies to a RUN_DIR; '{args.source}' is a scene file")
        scene, experiment = _open_scene(args)
        original = args.source
        save_as = args.source.with_name(f"{args.source.stem}-edited.yaml")
    try:  # viser and the evaluator, once the input is known to be good
        from ..editor import Editor
        from ..editor.app import free_save_path
    except ModuleNotFoundError as error:
        if error.name != "viser":
            raise
        raise UsageError("the editor needs viser, which is not installed (pip install 'mss-layout[editor]')") from None
    editor = Editor(scene, experiment, host=args.host, port=args.port, default_save=free_save_path(save_as), original=original)
    console.print(f"mss-layout edit: serving {scene.name} at {editor.url} (Ctrl-C to stop)")
    try:
        editor.server.sleep_forever()
    except KeyboardInterrupt:
        console.print("mss-layout edit: stopped")
    finally:
        editor.close()
    return 0


def _open_scene(args):
    from mss import load_scene

    from ..experiment import check_against_scene, load_experiment

    scene = load_scene(args.source)
    if args.experiment is None:
        return scene, None
    experiment, _ = load_experiment(args.experiment)
    check_against_scene(args.experiment, experiment, scene)
    return scene, experiment


def _open_candidate(args):
    """(layout, experiment, default save path) of the candidate of a RUN_DIR that args name."""
    from ..run_dir import open_run
    from ..run import best_candidate

    if args.experiment is not None:
        raise UsageError(f"--experiment: a RUN_DIR ('{args.source}') brings its own experiment; leave --experiment out")
    view = open_run(args.source)
    if args.candidate is None:
        candidate = best_candidate(view.candidates)
        if candidate is None:
            raise UsageError(f"{args.source}: no candidate met the constraints, so there is no best; name one with --candidate")
    elif 0 <= args.candidate < len(view.candidates):
        candidate = view.candidates[args.candidate]
    else:
        known = f"ids 0-{len(view.candidates) - 1}" if view.candidates else "no candidates yet"
        raise UsageError(f"--candidate {args.candidate}: no such candidate in {args.source} ({known})")
    run_dir = args.source.resolve()
    return view.layout(candidate), view.experiment, run_dir.parent / f"{run_dir.name}-candidate-{candidate.id}.yaml"
