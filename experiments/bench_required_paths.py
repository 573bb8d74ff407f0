"""What a required path costs the search: candidates per second without and with one path of 50 moves.

    python experiments/bench_required_paths.py [--budget 40] [--workers 1]

The satellite search (`relocate_satellite.yaml`, bundled lab, seed 0) runs twice into fresh
folders: as it is, and with `constraints.required_paths` naming a closed loop of 50 straight moves
of E (radius 1.5 m around the lab's centre, D 2.3-2.5 m high: above the satellite, so it stays
feasible for most layouts and every candidate pays the whole continuous check). The rate counts
evaluated candidates over the wall time of the whole run, start-up included.
"""

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from layout_opt.experiment import load_experiment
from layout_opt.run import RunSettings, run_to_end

HERE = Path(__file__).resolve().parent
MOVES = 50


def loop_of_e(coupling_offset: float) -> np.ndarray:
    """(MOVES + 1, 3) positions of E: a closed loop whose D stays 2.3-2.5 m high."""
    turn = np.linspace(0.0, 2 * np.pi, MOVES + 1)
    d = np.c_[2.75 + 1.5 * np.cos(turn), 2.5 + 1.5 * np.sin(turn), 2.4 + 0.1 * np.sin(2 * turn)]
    return d - [0.0, 0.0, coupling_offset]


def with_path(experiment_file: Path, folder: Path) -> Path:
    """A copy of the experiment in `folder` that also requires the loop (paths/loop.csv)."""
    data = yaml.safe_load(experiment_file.read_text())
    data["scene"] = str((experiment_file.parent / data["scene"]).resolve())
    _, scene = load_experiment(experiment_file)
    (folder / "paths").mkdir(parents=True, exist_ok=True)
    rows = "".join(f"{x:.6f},{y:.6f},{z:.6f}\n" for x, y, z in loop_of_e(scene.mss.coupling_offset))
    (folder / "paths" / "loop.csv").write_text("x,y,z\n" + rows)
    data.setdefault("constraints", {})["required_paths"] = ["paths/loop.csv"]
    path = folder / experiment_file.name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budget", type=int, default=40)
    parser.add_argument("--workers", type=int, default=1)
    args = parser.parse_args()
    folder = Path(tempfile.mkdtemp(prefix="bench-paths-"))
    plain = HERE / "relocate_satellite.yaml"
    print(f"relocate_satellite, cmaes, seed 0, budget {args.budget}, {args.workers} worker(s)")
    print("| required paths | evaluated | broke the path | seconds | candidates/s |\n| --- | ---: | ---: | ---: | ---: |")
    rates = []
    for label, experiment_file in (("none", plain), (f"one, {MOVES} moves", with_path(plain, folder))):
        experiment, scene = load_experiment(experiment_file)
        start = time.perf_counter()
        candidates = run_to_end(experiment, scene, folder / f"run-{len(rates)}", RunSettings("cmaes", args.budget, 0, args.workers))
        seconds = time.perf_counter() - start
        evaluated = sum(c.evaluated for c in candidates)
        broken = sum(c.status == "infeasible:required_path" for c in candidates)
        rates.append(evaluated / seconds)
        print(f"| {label} | {evaluated} | {broken} | {seconds:.1f} | {rates[-1]:.2f} |")
    print(f"ratio with / without: {rates[1] / rates[0]:.2f}")


if __name__ == "__main__":
    main()
