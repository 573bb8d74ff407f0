"""Time `mss-layout --help` against a bare interpreter that imports numpy and yaml.

Run: python experiments/bench_startup.py [--rounds 10]
Each command runs in a fresh process, in interleaved rounds (the fastest run of each counts), and
the ratios to `python -c "import numpy, yaml"` are printed from this one run. The evaluator
stack's import (`import mss.evaluate`) is timed alongside, for what `--help` no longer pays.
"""

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
COMMANDS = {
    'python -c "import numpy, yaml"': [sys.executable, "-c", "import numpy, yaml"],
    "mss-layout --help": [sys.executable, "-m", "layout_opt.cli", "--help"],
    "mss-layout evaluate --help": [sys.executable, "-m", "layout_opt.cli", "evaluate", "--help"],
    'python -c "import mss.evaluate"': [sys.executable, "-c", "import mss.evaluate"],
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--rounds", type=int, default=10)
    args = parser.parse_args()
    env = os.environ | {"PYTHONPATH": str(REPO)}
    fastest = dict.fromkeys(COMMANDS, float("inf"))
    for _ in range(args.rounds):
        for name, command in COMMANDS.items():
            start = time.perf_counter()
            subprocess.run(command, check=True, stdout=subprocess.DEVNULL, env=env, cwd=REPO)
            fastest[name] = min(fastest[name], time.perf_counter() - start)
    bare = fastest[next(iter(COMMANDS))]
    print(f"fastest of {args.rounds} interleaved rounds, each a fresh process")
    for name, seconds in fastest.items():
        print(f"  {name:<34} {seconds * 1e3:7.0f} ms  {seconds / bare:5.2f}x")


if __name__ == "__main__":
    main()
