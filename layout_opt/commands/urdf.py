"""`mss-layout urdf`: the MSS of a scene as the paper's reversed-tree URDF."""

from pathlib import Path

from rich.console import Console


def register(sub):
    p = sub.add_parser("urdf", help="write the MSS of a scene as a reversed-tree URDF")
    p.add_argument("scene", type=Path, help="scene YAML file")
    p.add_argument("-o", "--output", type=Path, required=True, help="URDF file to write")
    p.set_defaults(run=run)


def run(args, console: Console) -> int:
    from mss import check_creatable, load_scene, write_text_atomic

    from ..errors import UsageError

    if args.output.is_dir():
        raise UsageError(f"-o: '{args.output}' is a folder; give a file path such as {args.output / 'mss.urdf'}")
    check_creatable(args.output)  # names the file or folder in the way, not a temporary file
    scene = load_scene(args.scene)
    from mss import build_urdf

    write_text_atomic(args.output, build_urdf(scene))
    console.print(f"wrote {args.output} ({len(scene.mss.pulleys)} cables)")
    return 0
