"""How close the multi-objective search gets to the true volume / relocation front in 150 evaluations.

    python experiments/pareto_front.py [EXPERIMENT] [--grid 21] [--budget 150] [--seeds 0 1 2] [--out DIR]

EXPERIMENT (default `trade_off_satellite.yaml`: the mockup satellite in x and y on the bundled
lab) is run once as an exhaustive grid of GRID x GRID layouts, whose front is the reference, then
with each multi-objective optimiser (and cmaes, which maximises the volume only) for BUDGET
evaluations per seed. The score is the hypervolume of the front in (volume gain above the
baseline, relocation effort), up to the largest relocation of the grid, as a share of the
exhaustive front's; a continuous search may pass 100%. Also writes `figures/pareto_front.png`:
the exhaustive front and the default optimiser's (seed 0), its layouts named by candidate id.
"""

import argparse
import tempfile
import time
from pathlib import Path

from layout_opt.design_space import DesignSpace
from layout_opt.experiment import load_experiment
from layout_opt.front_plot import front_png
from layout_opt.pareto import front, hypervolume
from layout_opt.optimisers import FRONT_METHOD
from layout_opt.run import RunSettings, run_to_end

HERE = Path(__file__).resolve().parent
METHODS = ("motpe", "nsga2", "cmaes")


def front_hypervolume(candidates, baseline_volume: float, reference_relocation: float) -> float:
    members = front(candidates)
    return hypervolume([c.volumes["feasible_m3"] - baseline_volume for c in members], [c.relocation_m for c in members], reference_relocation)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("experiment", nargs="?", type=Path, default=HERE / "trade_off_satellite.yaml")
    parser.add_argument("--grid", type=int, default=21)
    parser.add_argument("--budget", type=int, default=150)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--methods", nargs="+", default=list(METHODS))
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    experiment, scene = load_experiment(args.experiment)
    folder = args.out or Path(tempfile.mkdtemp(prefix="pareto-front-"))
    start = time.perf_counter()
    grid_budget = args.grid ** len(DesignSpace.from_experiment(experiment, scene).axes) + 1
    exhaustive = run_to_end(experiment, scene, folder / "exhaustive", RunSettings("exhaustive", grid_budget, 0, 2))
    baseline_volume = exhaustive[0].volumes["feasible_m3"]
    reference_relocation = max(c.relocation_m for c in exhaustive)
    reference = front_hypervolume(exhaustive, baseline_volume, reference_relocation)
    print(f"{args.experiment.name}: exhaustive {args.grid}x{args.grid} grid, {len(exhaustive) - 1} layouts, {sum(c.evaluated for c in exhaustive)} "
          "evaluated with the baseline (the rest break a constraint) "
          f"in {time.perf_counter() - start:.0f} s; baseline {baseline_volume:.3f} m^3; front of {len(front(exhaustive))} layouts; "
          f"hypervolume {reference:.3f} m^3 m (relocation up to {reference_relocation:.2f} m)")
    print("| method | seed | evaluations | front size | hypervolume [m^3 m] | of exhaustive | time [s] |\n| --- | ---: | ---: | ---: | ---: | ---: | ---: |")
    shown = None
    for method in args.methods:
        for seed in args.seeds:
            start = time.perf_counter()
            candidates = run_to_end(experiment, scene, folder / f"{method}-{seed}", RunSettings(method, args.budget, seed, 2))
            seconds = time.perf_counter() - start
            value = front_hypervolume(candidates, baseline_volume, reference_relocation)
            print(f"| {method} | {seed} | {sum(c.evaluated for c in candidates)} | {len(front(candidates))} | {value:.3f} | {value / reference:.1%} | {seconds:.0f} |")
            if method == FRONT_METHOD and shown is None:
                shown = candidates
    if shown is not None:
        figure = HERE / "figures" / "pareto_front.png"
        figure.write_bytes(front_png(shown, title=f"{args.experiment.stem}: {FRONT_METHOD}, {args.budget} evaluations, seed {args.seeds[0]}",
                                     reference=front(exhaustive), reference_label=f"exhaustive {args.grid}x{args.grid} grid"))
        print(f"wrote {figure}")


if __name__ == "__main__":
    main()
