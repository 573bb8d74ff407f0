"""`mss-layout optimise`: search obstacle placements and pulley positions."""

from pathlib import Path

from rich.console import Console

from mss import DEFAULT_MAX_POINTS

from ..errors import UsageError
from ..optimisers import METHODS
from ..run_settings import EXECUTORS
from .outcome import add_json_flag


def register(sub):
    p = sub.add_parser("optimise", help="search obstacle placements and pulley positions for the largest feasible volume")
    p.add_argument("experiment", type=Path, help="experiment YAML file")
    p.add_argument("--out", type=Path, required=True, help="run folder (RUN_DIR)")
    p.add_argument("--budget", type=int, help="evaluated layouts, baseline included (overrides the file)")
    p.add_argument("--workers", type=int, help="worker processes (overrides the file)")
    p.add_argument("--seed", type=int, help="random seed (overrides the file)")
    p.add_argument("--method", choices=METHODS, help="optimiser (overrides the file; default auto; with objective.trade_off, auto means motpe)")
    p.add_argument("--resume", action="store_true", help="continue the run in RUN_DIR (or start it if missing)")
    p.add_argument("--no-record", action="store_true", help="do not write RUN_DIR/recording.rrd (the rerun review recording)")
    p.add_argument("--executor", choices=EXECUTORS, default="local", help="where candidates run: local processes (default) or a Dask cluster")
    p.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler address (tcp://host:8786), or 'local' for a LocalCluster of --workers processes")
    p.add_argument("--storage", metavar="URL", help="journal database (default sqlite:///RUN_DIR/study.db); drivers given the same URL share the run, e.g. postgresql://host/db")
    p.add_argument("--max-points", type=int, default=DEFAULT_MAX_POINTS, help=f"refuse scenes with larger grids (default {DEFAULT_MAX_POINTS:,})")
    add_json_flag(p)
    p.set_defaults(run=run)


def run(args, console: Console):
    from ..optimise_job import optimise

    for flag in ("budget", "workers"):
        value = getattr(args, flag)
        if value is not None and value < 1:
            raise UsageError(f"--{flag}: must be at least 1, got {value}")
    if args.seed is not None and args.seed < 0:
        raise UsageError(f"--seed: must be >= 0, got {args.seed}")
    if args.max_points < 1:
        raise UsageError(f"--max-points: must be at least 1, got {args.max_points}")
    if args.scheduler is not None and args.executor != "dask":
        raise UsageError("--scheduler: only with --executor dask")
    overrides = {k: getattr(args, k) for k in ("budget", "workers", "seed", "method", "executor", "scheduler") if getattr(args, k) is not None}
    return optimise(args.experiment, args.out, overrides, args.resume, console, record=not args.no_record, max_points=args.max_points, storage=args.storage)
