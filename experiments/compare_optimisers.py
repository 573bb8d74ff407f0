"""Compare the optimisers on the same evaluation budget, and say what `refine` adds.

Two problems on the bundled lab (pulley rails, obstacles where they are):
- small: the heights of two opposite pulleys (2 axes), where an exhaustive grid of 21 x 21 is
  the reference optimum; cmaes and refine get a tenth of its evaluations.
- large: all four pulleys on their rails (12 axes, experiments/move_pulleys.yaml); each method
  gets the same budget, and "cmaes+refine" spends the last generations of it refining cmaes's best.

    python experiments/compare_optimisers.py [--budget 60] [--out /tmp/compare]

Prints one table per problem: method, evaluations, best feasible volume, gain over the baseline,
share of the reference optimum (small problem), and wall time.
"""

import argparse
import copy
import tempfile
import time
from pathlib import Path

import yaml

from layout_opt.design_space import DesignSpace
from layout_opt.experiment import load_experiment
from layout_opt.optimisers.refine import GENERATION_SIZE as REFINE_GENERATION
from layout_opt.run import RunSettings, best_candidate, run_to_end
from mss.scene import load_scene, save_scene

HERE = Path(__file__).resolve().parent


def _run(experiment_file: Path, run_dir: Path, method: str, budget: int):
    experiment, scene = load_experiment(experiment_file)
    start = time.perf_counter()
    candidates = run_to_end(experiment, scene, run_dir, RunSettings(method, budget, 0, 1))
    return candidates, time.perf_counter() - start


def _write_experiment(folder: Path, data: dict, name: str) -> Path:
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _row(label, candidates, seconds, baseline, reference=None):
    best = best_candidate(candidates).volumes["feasible_m3"]
    evaluated = sum(c.evaluated for c in candidates)
    share = f"{100 * best / reference:.1f}%" if reference else "-"
    return f"| {label} | {evaluated} | {best:.3f} | {100 * (best / baseline - 1):+.1f}% | {share} | {seconds:.0f} |"


def _hybrid(experiment_file: Path, folder: Path, budget: int):
    """cmaes for most of the budget, then refine from cmaes's best layout."""
    refine_budget = 2 * REFINE_GENERATION
    first, seconds = _run(experiment_file, folder / "hybrid_cmaes", "cmaes", budget - refine_budget)
    experiment, _ = load_experiment(experiment_file)
    best = best_candidate(first)
    space = DesignSpace.from_experiment(experiment, load_scene(experiment.scene))
    save_scene(space.layout(best.values, baseline=best.id == 0), folder / "hybrid_start.yaml")
    data = yaml.safe_load(experiment_file.read_text())
    data["scene"] = str(folder / "hybrid_start.yaml")
    second, more = _run(_write_experiment(folder, data, "hybrid_refine"), folder / "hybrid_refine", "refine", refine_budget + 1)
    return first + second[1:], seconds + more, best.volumes["feasible_m3"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budget", type=int, default=60, help="evaluations per method on the large problem")
    parser.add_argument("--out", type=Path, default=Path(tempfile.mkdtemp(prefix="compare-")))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    large = HERE / "move_pulleys.yaml"
    data = yaml.safe_load(large.read_text())
    data["scene"] = str((HERE / data["scene"]).resolve())
    small = copy.deepcopy(data)
    small["search"] = {"pulleys": {"p1": {"z": [3.2, 3.9]}, "p3": {"z": [3.2, 3.9]}}}
    small_file = _write_experiment(args.out, small, "small")
    header = "| method | evaluations | best feasible [m^3] | gain | of exhaustive optimum | time [s] |\n| --- | ---: | ---: | ---: | ---: | ---: |"

    exhaustive, seconds = _run(small_file, args.out / "small_exhaustive", "exhaustive", 442)
    baseline = exhaustive[0].volumes["feasible_m3"]
    optimum = best_candidate(exhaustive).volumes["feasible_m3"]
    print("small problem: p1.z and p3.z in [3.2, 3.9] m")
    print(header)
    print(_row("exhaustive 21x21", exhaustive, seconds, baseline, optimum))
    for method in ("cmaes", "refine"):
        candidates, seconds = _run(small_file, args.out / f"small_{method}", method, 44)
        print(_row(method, candidates, seconds, baseline, optimum))

    print(f"\nlarge problem: four pulleys on rails (12 axes), budget {args.budget}")
    print(header)
    for method in ("exhaustive", "cmaes", "refine"):
        candidates, seconds = _run(large, args.out / f"large_{method}", method, args.budget)
        baseline = candidates[0].volumes["feasible_m3"]
        print(_row(method, candidates, seconds, baseline))
    candidates, seconds, before = _hybrid(large, args.out, args.budget)
    print(_row("cmaes+refine", candidates, seconds, baseline))
    after = best_candidate(candidates).volumes["feasible_m3"]
    print(f"\nrefine after cmaes: {before:.3f} -> {after:.3f} m^3 ({after - before:+.3f} m^3) with {2 * REFINE_GENERATION} of the {args.budget} evaluations")


if __name__ == "__main__":
    main()
