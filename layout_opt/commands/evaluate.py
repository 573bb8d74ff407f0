"""`mss-layout evaluate`: feasibility maps of one scene (summary, maps.npz, STL maps)."""

import math
from pathlib import Path

from rich.console import Console
from rich.markup import escape
from rich.table import Table

from mss import DEFAULT_MAX_POINTS, check_creatable, check_grid_size, staged_folder

from ..errors import UsageError
from ..output_folder import check_output_folder
from .outcome import Outcome, add_json_flag


def register(sub):
    p = sub.add_parser("evaluate", help="feasibility maps of one scene: summary, maps.npz, STL maps")
    p.add_argument("scene", type=Path, help="scene YAML file")
    p.add_argument("--out", type=Path, required=True, help="output folder (created after validation)")
    p.add_argument("--method", choices=("fast", "reference"), default="fast", help="fast (default) or the per-point reference")
    p.add_argument("--inflate", type=float, default=0.0, metavar="M", help="grow the STL maps by M metres (default 0)")
    p.add_argument("--rrd", type=Path, metavar="FILE", help="also record the scene for the rerun viewer (open with: rerun FILE)")
    p.add_argument("--max-points", type=int, default=DEFAULT_MAX_POINTS, help=f"refuse larger grids (default {DEFAULT_MAX_POINTS:,})")
    p.add_argument(
        "--maps", choices=("safe", "grid"), default="safe",
        help="safe (default): STL maps that contain every non-feasible position (mss.safe_maps; summary.json states "
        "their volumes and over-reach); grid: today's surfaces around the grid points (faster, not conservative)",
    )
    p.add_argument(
        "--collision-map", choices=("grid", "exact"), default="grid",
        help="with --maps grid: collision_map.stl from the grid (default) or the exact mesh of mss.exact_map (adds exact_volume_m3)",
    )
    add_json_flag(p)
    p.set_defaults(run=run)


def run(args, console: Console) -> Outcome:
    from mss import load_scene

    if not (0 <= args.inflate < math.inf):
        raise UsageError(f"--inflate: must be a finite length >= 0 in metres, got {args.inflate}")
    if args.max_points < 1:
        raise UsageError(f"--max-points: must be at least 1, got {args.max_points}")
    if args.collision_map == "exact" and args.inflate > 0:
        raise UsageError("--inflate: applies to grid maps only; with --collision-map exact leave it at 0")
    if args.rrd is not None and (args.rrd.is_dir() or args.rrd.suffix != ".rrd"):
        raise UsageError(f"--rrd: '{args.rrd}' must be a file path ending in .rrd (not a folder)")
    if args.rrd is not None:
        check_creatable(args.rrd)  # refused now, not after the outputs were written
    from ..progress import mesh_progress

    with mesh_progress(console) as progress:
        scene = load_scene(args.scene, progress=progress)
    check_grid_size(scene.workspace, args.max_points, args.scene)
    extent = max(high - low for low, high in zip(scene.workspace.min, scene.workspace.max))
    if args.inflate > extent:
        raise UsageError(f"--inflate: {args.inflate:g} m is more than the workspace is long ({extent:g} m); give a margin of a few cm")
    if args.maps == "safe" and (args.inflate > 0 or args.collision_map == "exact"):
        raise UsageError("--inflate and --collision-map apply to grid maps only; add --maps grid (safe maps contain the exact collision map)")
    check_output_folder(args.out, "timing.json", "evaluate output")
    from mss import evaluate_scene  # the evaluator stack, once the input is known to be good

    from ..evaluation_files import summary, write_evaluation
    from ..progress import stage_progress

    with stage_progress(console, enabled=args.method == "reference") as progress:
        maps = evaluate_scene(scene, args.method, progress=progress)
    exact = safe = None
    if args.maps == "safe":
        from mss import build_safe_maps

        safe = build_safe_maps(scene)
    if args.collision_map == "exact":
        from mss import exact_collision_map

        exact = exact_collision_map(scene)
        maps.timings["exact_collision_map"] = sum(exact.timings.values())
    data = summary(maps, scene.name, args.scene, args.method, exact_volume=None if exact is None else exact.volume, safe=safe)
    with staged_folder(args.out) as staging:  # a failure or Ctrl-C leaves --out as it was
        timings = write_evaluation(
            staging, maps, data, args.inflate, scene.mss.coupling_offset, collision_mesh=None if exact is None else exact.mesh, safe=safe
        )
    _print_volumes(console, data, timings, args.out)
    if args.rrd is not None:
        from ..recording import record_scene

        args.rrd.parent.mkdir(parents=True, exist_ok=True)
        record_scene(args.rrd, scene, maps)
        console.print(f"wrote {args.rrd} (open with: rerun {args.rrd})")
    written = sorted(p.name for p in args.out.iterdir() if p.is_file())
    return Outcome(0, {"out": str(args.out), "files": written, "rrd": None if args.rrd is None else str(args.rrd), "summary": data, "seconds": timings})


def _print_volumes(console: Console, data: dict, timings: dict, out: Path) -> None:
    table = Table(title=f"{data['scene']}: {data['grid']['count']} grid points, method {data['method']}")
    table.add_column("set")
    table.add_column(escape("volume [m^3]"), justify="right")  # "[m^3]" would be read as markup
    table.add_column("share", justify="right")
    table.add_column("points", justify="right")
    workspace = data["volume_m3"]["workspace"]
    for key, volume in data["volume_m3"].items():
        table.add_row(key.replace("_", " "), f"{volume:.3f}", f"{volume / workspace:6.1%}", str(data["counts"][key]))
    console.print(table)
    if "safe_maps" in data:
        safe = data["safe_maps"]
        volumes = ", ".join(f"{key.replace('_', ' ')} {volume:.3f} m^3" for key, volume in safe["volume_m3"].items())
        console.print(f"safe maps (the STL files; every non-feasible position inside): {volumes}; "
                      f"over-reach at most {max(safe['over_reach_m'].values()):.3f} m")
    if "exact_volume_m3" in data:
        console.print(f"exact collision map (collision_map.stl): {data['exact_volume_m3']['collision_infeasible']:.4f} m^3")
    blocking = ", ".join(f"{name} {count}" for name, count in data["blocked_by"].items())
    console.print(f"points blocked by: {blocking or 'nothing'}")
    console.print("seconds: " + ", ".join(f"{stage} {seconds:.3f}" for stage, seconds in timings.items()))
    console.print(f"wrote {out}/")
