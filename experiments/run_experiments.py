"""Run the three layout experiments on the bundled lab and print the table of experiments/README.md.

    python experiments/run_experiments.py [--out runs/] [--budget N] [--workers K]

Each experiment runs `mss-layout optimise` (its file's optimiser settings unless overridden) into
OUT/<name>, resuming what is there, and the table gives baseline and best feasible volume, the
gain, the evaluations and the wall time.
"""

import argparse
import csv
import json
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
EXPERIMENTS = ["relocate_satellite", "move_pulleys", "relocate_and_move_pulleys"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("runs"))
    parser.add_argument("--budget", type=int)
    parser.add_argument("--workers", type=int)
    args = parser.parse_args()
    rows = []
    for name in EXPERIMENTS:
        command = [sys.executable, "-m", "layout_opt.cli", "optimise", str(HERE / f"{name}.yaml"), "--out", str(args.out / name), "--resume"]
        for flag in ("budget", "workers"):
            if getattr(args, flag) is not None:
                command += [f"--{flag}", str(getattr(args, flag))]
        start = time.perf_counter()
        subprocess.run(command, check=True)
        seconds = time.perf_counter() - start
        summary = json.loads((args.out / name / "best" / "summary.json").read_text())
        with (args.out / name / "candidates.csv").open() as file:
            candidates = list(csv.DictReader(file))
        evaluated = sum(not row["status"].startswith("rejected") for row in candidates)
        best = summary["baseline_volume_m3"] + summary["improvement_m3"]
        rows.append((name, summary["baseline_volume_m3"], best, 100 * (summary["improvement_ratio"] - 1), evaluated, len(candidates) - evaluated, seconds))
    print("| experiment | baseline feasible [m^3] | best feasible [m^3] | gain | evaluations | rejected | time [s] |")
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: |")
    for name, baseline, best, gain, evaluated, rejected, seconds in rows:
        print(f"| {name} | {baseline:.2f} | {best:.2f} | {gain:+.1f}% | {evaluated} | {rejected} | {seconds:.0f} |")


if __name__ == "__main__":
    main()
