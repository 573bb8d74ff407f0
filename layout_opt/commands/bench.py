"""`mss-layout bench`: time the fast evaluator against the paper's per-point reference.

Runs `mss.bench` (the paper's grid, search reuse and the scaling table); see it for what is
measured and how. Without SCENE it times the repository's bundled lab, so an installed copy
outside a checkout needs SCENE. `--search` times the search instead (`layout_opt.search_bench`:
the evaluator alone, the loop, the local pool and Dask on the same candidates; SCENE is then an
experiment file, by default the bundled satellite search).
"""

from pathlib import Path

from rich.console import Console

from mss import DEFAULT_MAX_POINTS, check_creatable, check_grid_size

from ..errors import UsageError

DEFAULT_SCENE = Path(__file__).resolve().parents[2] / "scenes" / "oos_lab" / "scene.yaml"  # in a checkout


def register(sub):
    p = sub.add_parser("bench", help="time the fast evaluator against the per-point reference; scaling table")
    p.add_argument("scene", nargs="?", type=Path, help="scene YAML file (default: the bundled lab of a checkout)")
    p.add_argument("--quick", action="store_true", help="reference on 2,000 random grid points, its full cost extrapolated")
    p.add_argument("--no-scaling", action="store_true", help="skip the scaling table (10^3 .. 10^6 points, 10^2 .. 10^5 triangles)")
    p.add_argument("--repeats", type=int, metavar="N",
                   help="warm calls per timing, the minimum reported (default 20); with --search: runs of each configuration, in turn, the fastest kept (default 1)")
    p.add_argument("--search", action="store_true", help="time the search instead: evaluator alone, loop, pool, Dask; recording size (SCENE: an experiment)")
    p.add_argument("--budget", type=int, default=40, metavar="N", help="with --search: evaluations per configuration (default 40)")
    p.add_argument("--json", type=Path, metavar="FILE", help="also write the figures to FILE")
    p.add_argument("--max-points", type=int, default=DEFAULT_MAX_POINTS, help=f"refuse larger grids (default {DEFAULT_MAX_POINTS:,})")
    p.set_defaults(run=run)


def run(args, console: Console) -> int:
    from mss import bench_main, load_scene

    if args.repeats is not None and args.repeats < 1:
        raise UsageError(f"--repeats: must be at least 1, got {args.repeats}")
    if args.search:
        return _search(args)
    args.repeats = args.repeats or 20
    if args.max_points < 1:
        raise UsageError(f"--max-points: must be at least 1, got {args.max_points}")
    if args.json is not None and (args.json.is_dir() or not args.json.parent.is_dir()):
        raise UsageError(f"--json: '{args.json}' must be a file path in an existing folder (not a folder)")
    if args.json is not None:
        check_creatable(args.json)  # a read-only folder is refused now, not after minutes of timing
    if args.scene is None:
        if not DEFAULT_SCENE.is_file():
            raise UsageError("SCENE: this installed copy has no bundled lab (it is in the repository's scenes/); give a scene file")
        args.scene = DEFAULT_SCENE
    scene = load_scene(args.scene)  # refuse a bad scene in one line before timing anything
    check_grid_size(scene.workspace, args.max_points, args.scene)
    argv = [str(args.scene), "--repeats", str(args.repeats), "--max-points", str(args.max_points)]
    argv += ["--quick"] if args.quick else []
    argv += ["--no-scaling"] if args.no_scaling else []
    argv += ["--json", str(args.json)] if args.json else []
    return bench_main(argv)


def _search(args) -> int:
    from ..experiment import load_experiment
    from ..search_bench import DEFAULT_EXPERIMENT, main

    experiment = args.scene or DEFAULT_EXPERIMENT
    if args.budget < 1:
        raise UsageError(f"--budget: must be at least 1, got {args.budget}")
    if not experiment.is_file():
        raise UsageError("EXPERIMENT: this installed copy has no bundled experiment (it is in the repository's experiments/); give one")
    load_experiment(experiment)  # refuse a bad experiment in one line before timing anything
    return main([str(experiment), "--budget", str(args.budget), "--repeats", str(args.repeats or 1)])
