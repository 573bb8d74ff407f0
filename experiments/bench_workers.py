"""Candidates per second with 1 and 2 workers, locally and on a Dask LocalCluster, same problem.

    python experiments/bench_workers.py [EXPERIMENT] [--budget 40]

Each configuration runs the same search (same seed, so the same candidates) into a fresh folder;
the rate counts evaluated candidates over the wall time of the whole run, start-up included.
"""

import argparse
import tempfile
import time
from pathlib import Path

from layout_opt.experiment import load_experiment
from layout_opt.run import RunSettings, run_to_end

HERE = Path(__file__).resolve().parent
CONFIGURATIONS = [("local", 1), ("local", 2), ("dask", 1), ("dask", 2)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("experiment", nargs="?", type=Path, default=HERE / "relocate_satellite.yaml")
    parser.add_argument("--budget", type=int, default=40)
    args = parser.parse_args()
    experiment, scene = load_experiment(args.experiment)
    folder = Path(tempfile.mkdtemp(prefix="bench-workers-"))
    print(f"{args.experiment.name}, budget {args.budget}, {scene.workspace.spacing} m grid")
    print("| executor | workers | evaluated | seconds | candidates/s |\n| --- | ---: | ---: | ---: | ---: |")
    for executor, workers in CONFIGURATIONS:
        settings = RunSettings("cmaes", args.budget, 0, workers, executor, "local" if executor == "dask" else None)
        start = time.perf_counter()
        candidates = run_to_end(experiment, scene, folder / f"{executor}-{workers}", settings)
        seconds = time.perf_counter() - start
        evaluated = sum(c.evaluated for c in candidates)
        print(f"| {executor} | {workers} | {evaluated} | {seconds:.1f} | {evaluated / seconds:.2f} |")


if __name__ == "__main__":
    main()
