"""Candidates per second of the search, from the evaluator alone to a Dask cluster, in one run.

    mss-layout bench --search [EXPERIMENT] [--budget N] [--repeats R]      (python experiments/bench_search.py ...)

Each configuration is a fresh process (start-up included, as a user sees it) on the same
candidates (same method and seed): the evaluator alone (`objective.assess` on the candidates the
loop evaluated, one `Evaluator`, nothing else), `mss-layout optimise` with one worker and the
recording on, the local pool of two, and a Dask LocalCluster of two; then the recording's size per
evaluated candidate, over the whole file and beyond what a run writes before its first candidate
(a fixed cost, whatever the number of candidates). Ratios are between figures of this same run
(the machine is shared); with `--repeats R` the configurations run R times in turn and each keeps
its fastest, so that a spell of load from other jobs does not fall on one configuration only.
"""

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

DEFAULT_EXPERIMENT = Path(__file__).resolve().parents[1] / "experiments" / "relocate_satellite.yaml"  # in a checkout
CONFIGURATIONS = (("loop, 1 worker", ["--workers", "1"]), ("local pool, 2 workers", ["--workers", "2"]),
                  ("Dask LocalCluster, 2 workers", ["--workers", "2", "--executor", "dask", "--scheduler", "local"]))


def evaluate_only(run_dir: Path) -> int:
    """Assess the evaluated candidates of `run_dir` in this process (the evaluator alone); their count."""
    from mss import Evaluator

    from .run_dir import open_run
    from .objective import assess

    view = open_run(run_dir)
    evaluator = Evaluator()
    evaluated = [c for c in view.candidates if c.evaluated]
    for candidate in evaluated:
        assess(view.space.layout(candidate.values, baseline=candidate.id == 0), view.experiment, evaluator)
    return len(evaluated)


def _timed(argv: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run([sys.executable, *argv], check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("experiment", nargs="?", type=Path, default=DEFAULT_EXPERIMENT)
    parser.add_argument("--budget", type=int, default=40)
    parser.add_argument("--method", default="cmaes")
    parser.add_argument("--repeats", type=int, default=1, help="runs of each configuration, in turn; the fastest is kept")
    parser.add_argument("--evaluate-only", type=Path, metavar="RUN_DIR", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.evaluate_only is not None:
        evaluate_only(args.evaluate_only)
        return 0
    folder = Path(tempfile.mkdtemp(prefix="bench-search-"))
    first = folder / "run0-0"  # the loop's first run: its candidates are the evaluator's, its recording is sized
    seconds = {"evaluator alone": float("inf")} | {name: float("inf") for name, _ in CONFIGURATIONS}
    for repeat in range(args.repeats):
        for index, (name, flags) in enumerate(CONFIGURATIONS):
            run = folder / f"run{index}-{repeat}"
            seconds[name] = min(seconds[name], _timed(["-m", "layout_opt.cli", "optimise", str(args.experiment), "--out", str(run),
                                                       "--budget", str(args.budget), "--method", args.method, "--seed", "0", *flags]))
        seconds["evaluator alone"] = min(seconds["evaluator alone"], _timed(["-m", "layout_opt.search_bench", "--evaluate-only", str(first)]))
    from .run_dir import open_run

    evaluated = sum(c.evaluated for c in open_run(first).candidates)
    print(f"{args.experiment.name}: {args.method}, seed 0, {evaluated} evaluated candidates, each configuration a fresh process"
          + (f", the fastest of {args.repeats} runs in turn" if args.repeats > 1 else ""))
    print("| configuration | seconds | candidates/s |\n| --- | ---: | ---: |")
    for name, value in seconds.items():
        print(f"| {name} | {value:.1f} | {evaluated / value:.2f} |")
    loop, alone = seconds["loop, 1 worker"], seconds["evaluator alone"]
    dask, pool = seconds["Dask LocalCluster, 2 workers"], seconds["local pool, 2 workers"]
    size, static = (first / "recording.rrd").stat().st_size / 1000, static_recording_bytes(args.experiment, folder, first.name) / 1000
    print(f"loop / evaluator alone: {loop / alone:.2f} (target <= 1.5); Dask / pool: {dask / pool:.2f} (target <= 1.2); "
          f"recording {size / evaluated:.1f} kB per evaluated candidate, {(size - static) / evaluated:.1f} kB beyond the "
          f"{static:.0f} kB a run writes before its first candidate (target <= 40)")
    return 0


def static_recording_bytes(experiment_path: Path, folder: Path, name: str) -> int:
    """Bytes of the recording a run writes before its first candidate (the lab, the obstacles, the
    legend, the blueprint) named `name`: what a recording costs whatever the number of candidates."""
    from .design_space import DesignSpace
    from .experiment import load_experiment
    from .recording import Recorder

    experiment, scene = load_experiment(experiment_path)
    path = folder / "static.rrd"
    with Recorder(path, scene, DesignSpace.from_experiment(experiment, scene), experiment, name=name):
        pass
    return path.stat().st_size


if __name__ == "__main__":
    sys.exit(main())
