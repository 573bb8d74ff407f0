"""Compare the optimisers on layout problems with known optima (benchmark_problems.py).

For every problem and method, five seeds, the best feasible volume found within 40, 80, 150 and
300 evaluations, as a share of the known optimum: median and worst over the seeds.

    python experiments/compare_optimisers.py [--problems crate rails lab] [--seeds 5] [--jobs 2]
    python experiments/compare_optimisers.py --establish [--problems ...] [--budget 4000]

`cmaes` and `refine` propose the same whatever the budget, so one run of the largest budget
gives every smaller one (its first B evaluations); `auto` and `exhaustive` plan by the budget
and get a run per budget. `lab` also gets `auto` at 2,000 (`--long`). `--establish` runs the long
searches that give the known optima (experiments/known_optima.json): the exhaustive grid for
`crate`, and for the others `auto` and `cmaes` with a large budget from two seeds each, then
`refine` from the best layout; a benchmark run that beats a known optimum is reported, and the
table is taken against the better one.
"""

import argparse
import json
import statistics
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import benchmark_problems
import optuna
from mss import save_scene

from layout_opt.design_space import DesignSpace
from layout_opt.experiment import load_experiment
from layout_opt.journal import STUDY_NAME
from layout_opt.run import RunSettings, run_to_end

HERE = Path(__file__).resolve().parent
KNOWN = HERE / "known_optima.json"
BUDGETS = (40, 80, 150, 300)
LONG = {"lab": 2000}
BUDGET_FREE = ("cmaes", "refine")  # proposals independent of the budget


METHODS = {"crate": ["auto", "cmaes", "exhaustive"], "rails": ["auto", "cmaes", "refine"], "lab": ["auto", "cmaes"]}
REFINE_BUDGET = 150  # refine stalls long before: its curve is flat from there
SEEDS, ESTABLISH_SEEDS = 5, 2  # per method: of the benchmark, and of the long runs (each of auto and cmaes)
REFINE_FROM_BEST = 40  # evaluations of refine from the best long run's layout (--establish)


def methods(problem: str) -> list[str]:
    """exhaustive where its grid means something (2 axes); refine where pulleys alone move."""
    return METHODS[problem]


def run(task: tuple) -> dict:
    """One run of (problem, method, budget, seed) in `folder`: the best-so-far curve."""
    problem, method, budget, seed, folder = task
    folder = Path(folder) / f"{problem}-{method}-{budget}-{seed}"
    experiment, scene = load_experiment(benchmark_problems.write(problem, folder / "problem"))
    start = time.perf_counter()
    run_to_end(experiment, scene, folder / "run", RunSettings(method, budget, seed, 1))
    return summarise(folder, problem, method, budget, seed) | {"seconds": time.perf_counter() - start}


def summarise(folder: Path, problem: str, method: str, budget: int, seed: int) -> dict:
    """The best-so-far curve over the evaluations of the run journaled in `folder`/run."""
    study = optuna.load_study(study_name=STUDY_NAME, storage=f"sqlite:///{folder / 'run' / 'study.db'}")
    best, curve, rejected, winner = 0.0, [], 0, None
    for trial in sorted(study.get_trials(deepcopy=False), key=lambda t: t.number):
        status = trial.user_attrs.get("status", "pending") if trial.state.is_finished() else "pending"
        if status.startswith("rejected") or status == "pending":
            rejected += status != "pending"
            continue
        if status == "ok" and trial.user_attrs["feasible_m3"] > best:
            best, winner = trial.user_attrs["feasible_m3"], trial.params
        curve.append(best)
    return {"problem": problem, "method": method, "budget": budget, "seed": seed, "curve": curve, "rejected": rejected, "best_values": winner}


def collect(folder: Path) -> list[dict]:
    """Summaries of every finished run under `folder` (named problem-method-budget-seed)."""
    results = []
    for run_dir in sorted(Path(folder).glob("*-*-*-*")):
        problem, method, budget, seed = run_dir.name.split("-")
        if (run_dir / "run" / "study.db").is_file():
            summary = summarise(run_dir, problem, method, int(budget), int(seed))
            if len(summary["curve"]) >= int(budget) or method == "exhaustive":  # a grid may hold fewer admissible points
                results.append(summary)
    return results


def tasks_for(problem: str, seeds: int, folder: Path, long: bool) -> list[tuple]:
    tasks = []
    for method in methods(problem):
        budgets = [REFINE_BUDGET if method == "refine" else max(BUDGETS)] if method in BUDGET_FREE else list(BUDGETS)
        if long and method == "auto" and problem in LONG:
            budgets.append(LONG[problem])
        for budget in budgets:
            for seed in range(1 if method in ("exhaustive", "refine") else seeds):
                tasks.append((problem, method, budget, seed, str(folder)))
    return tasks


def share(results: list[dict], method: str, budget: int, known: float) -> str:
    """'median / worst' % of the known optimum within `budget` evaluations, over the seeds."""
    runs = [r for r in results if r["method"] == method and (r["budget"] == budget or (method in BUDGET_FREE and r["budget"] >= budget))]
    if not runs:
        return "-"
    found = [100 * r["curve"][min(budget, len(r["curve"])) - 1] / known for r in runs]
    if len(found) == 1:
        return f"{found[0]:.1f}%"
    return f"{statistics.median(found):.1f}% / {min(found):.1f}%"


def table(problem: str, results: list[dict], known: float) -> str:
    budgets = list(BUDGETS) + ([LONG[problem]] if any(r["budget"] == LONG.get(problem) for r in results) else [])
    lines = [f"| {problem} | " + " | ".join(str(b) for b in budgets) + " | rejected/run |", "| --- |" + " ---: |" * (len(budgets) + 1)]
    for method in methods(problem):
        mine = [r for r in results if r["method"] == method]
        if not mine:
            continue
        rejected = statistics.median(r["rejected"] for r in mine if r["budget"] == max(r["budget"] for r in mine))
        lines.append(f"| {method} | " + " | ".join(share(results, method, b, known) for b in budgets) + f" | {rejected:.0f} |")
    return "\n".join(lines)


def refine_from(result: dict, folder: Path) -> dict:
    """`refine` (IPOPT on the tension surrogate, the pulleys moved) from the best layout of `result`:
    the problem again with that layout as its baseline."""
    problem = result["problem"]
    folder = Path(folder) / f"{problem}-refine_from_best-{REFINE_FROM_BEST}-0"
    experiment, scene = load_experiment(benchmark_problems.write(problem, folder / "problem"))
    space = DesignSpace.from_experiment(experiment, scene)
    save_scene(space.layout([result["best_values"][name] for name in space.names]), folder / "problem" / "scene.yaml")
    experiment, scene = load_experiment(folder / "problem" / "experiment.yaml")
    run_to_end(experiment, scene, folder / "run", RunSettings("refine", REFINE_FROM_BEST, 0, 1))
    return summarise(folder, problem, "refine_from_best", REFINE_FROM_BEST, 0)


def establish(problems: list[str], budget: int, seeds: int, folder: Path, jobs: int, searches: list[str]) -> None:
    """The known optima: the exhaustive 41 x 41 grid for crate; for the others the `searches`
    (default `auto` and `cmaes`) with `budget` evaluations from `seeds` seeds each (100, 101,
    ...), then `refine` from the best layout; the best of these is written to known_optima.json
    if it beats the one there. A run already in `folder` is resumed (a finished one read back)."""
    known = json.loads(KNOWN.read_text()) if KNOWN.exists() else {}
    tasks = []
    for problem in problems:
        if problem == "crate":
            tasks.append((problem, "exhaustive", 41 * 41 + 1, 0, str(folder)))
        else:
            tasks += [(problem, method, budget, seed, str(folder)) for method in searches for seed in range(100, 100 + seeds)]
    with ProcessPoolExecutor(jobs) as pool:
        results = list(pool.map(run, tasks))
    for problem in problems:
        if problem != "crate":
            results.append(refine_from(max((r for r in results if r["problem"] == problem), key=lambda r: r["curve"][-1]), folder))
    for result in results:
        found, entry = result["curve"][-1], known.get(result["problem"], {})
        print(f"{result['problem']} {result['method']} {result['budget']} seed {result['seed']}: {found:.3f} m^3", flush=True)
        if found > entry.get("feasible_m3", 0.0):
            how = f"{result['method']}, budget {result['budget']}, seed {result['seed']}, best of compare_optimisers.py --establish --budget {budget}"
            known[result["problem"]] = {"feasible_m3": round(found, 3), "found_by": how, "values": result["best_values"]}
    KNOWN.write_text(json.dumps(known, indent=2) + "\n")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problems", nargs="+", default=list(benchmark_problems.PROBLEMS), choices=list(benchmark_problems.PROBLEMS))
    parser.add_argument("--seeds", type=int, help=f"seeds per method (default {SEEDS}; with --establish {ESTABLISH_SEEDS})")
    parser.add_argument("--jobs", type=int, default=2, help="runs in parallel (each on one process)")
    parser.add_argument("--no-long", action="store_true", help="skip auto at 2,000 evaluations on lab")
    parser.add_argument("--establish", action="store_true", help="run the long searches for the known optima instead")
    parser.add_argument("--budget", type=int, default=4000, help="with --establish: evaluations per long run")
    parser.add_argument("--searches", nargs="+", default=["auto", "cmaes"], choices=["auto", "cmaes"], help="with --establish: the methods of the long runs")
    parser.add_argument("--collect", type=Path, metavar="OUT", help="print the tables of the finished runs in an earlier --out instead of running")
    parser.add_argument("--out", type=Path, default=Path(tempfile.mkdtemp(prefix="compare-", dir="/dev/shm" if Path("/dev/shm").is_dir() else None)))
    args = parser.parse_args()
    if args.establish:
        return establish(args.problems, args.budget, args.seeds or ESTABLISH_SEEDS, args.out, args.jobs, args.searches)
    known, seeds = json.loads(KNOWN.read_text()), args.seeds or SEEDS
    if args.collect is not None:
        results = collect(args.collect)
    else:
        tasks = [t for p in args.problems for t in tasks_for(p, seeds, args.out, not args.no_long)]
        with ProcessPoolExecutor(args.jobs) as pool:
            results = list(pool.map(run, tasks))
        (args.out / "results.json").write_text(json.dumps(results))
        print(f"results: {args.out / 'results.json'}")
    for problem in args.problems:
        mine = [r for r in results if r["problem"] == problem]
        if not mine:
            continue
        best = max(r["curve"][-1] for r in mine)
        reference = max(known[problem]["feasible_m3"], best)
        note = f"; a run here found {best:.3f} m^3, above the known {known[problem]['feasible_m3']:.3f}" if round(best, 3) > known[problem]["feasible_m3"] else ""
        print(f"\n{problem}: % of the known optimum {reference:.3f} m^3 (median / worst of {seeds} seeds){note}")
        print(table(problem, mine, reference))


if __name__ == "__main__":
    main()
