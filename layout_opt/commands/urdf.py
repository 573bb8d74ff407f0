"""`mss-layout urdf`: the MSS of a scene as the paper's reversed-tree URDF."""

from pathlib import Path

from rich.console import Console


def register(sub):
    p = sub.add_parser("urdf", help="write the MSS of a scene as a reversed-tree URDF")
    p.add_argument("scene", type=Path, help="scene YAML file")
    p.add_argument("-o", "--output", type=Path, required=True, help="URDF file to write")
    p.set_defaults(run=run)


def run(args, console: Console) -> int:
    from mss import load_scene, write_text_atomic

    scene = load_scene(args.scene)
    from mss import build_urdf

    write_text_atomic(args.output, build_urdf(scene))
    console.print(f"wrote {args.output} ({len(scene.mss.pulleys)} cables)")
    return 0
