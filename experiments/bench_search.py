"""Candidates per second of the search, evaluator alone to Dask: `layout_opt.search_bench` (the same as
`mss-layout bench --search`).

Run: python experiments/bench_search.py [EXPERIMENT] [--budget N]
"""

import sys

from layout_opt.search_bench import main

if __name__ == "__main__":
    sys.exit(main())
