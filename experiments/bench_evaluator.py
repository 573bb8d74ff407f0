"""Time the fast evaluator against the per-point reference: `mss.bench` (the same as `mss-layout bench`).

Run: python experiments/bench_evaluator.py [SCENE] [--quick] [--no-scaling] [--repeats N] [--max-points N]
"""

import sys

from mss.bench import main

if __name__ == "__main__":
    sys.exit(main())
