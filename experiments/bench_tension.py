"""Time the fast and the reference tension margin on random points below the lab's pulleys.

Run: python experiments/bench_tension.py [--points 24000] [--reference-points 24000]
Prints, for 4 cables (closed form) and 5 cables (batched HiGHS LP), the wall time of each path,
the ratio measured in this run and the largest margin difference between them.
"""

import argparse

import numpy as np

from mss.tension import tension_margin, tension_margin_reference
from mss.timing import timed

PULLEYS = np.array([(-0.5, -0.5, 3.5), (6.0, -0.5, 3.5), (6.0, 5.5, 3.5), (-0.5, 5.5, 3.5)])
FIFTH_PULLEY = (2.75, 2.5, 3.6)
BOX = np.array([(0.0, 0.0, 0.5), (5.5, 5.0, 3.0)])  # lower and upper corner [m]
LIMITS, FORCE = (50.0, 800.0), (500.0, 500.0)  # [N]


def directions(pulleys: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(N, m, 3) unit directions from each point towards each pulley."""
    cables = pulleys[None] - points[:, None]
    return cables / np.linalg.norm(cables, axis=2, keepdims=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--points", type=int, default=24_000)
    parser.add_argument("--reference-points", type=int, default=24_000)
    args = parser.parse_args()
    points = np.random.default_rng(0).uniform(BOX[0], BOX[1], (args.points, 3))
    for name, pulleys, repeats in (("4 cables", PULLEYS, 20),
                                   ("5 cables", np.vstack([PULLEYS, FIFTH_PULLEY]), 1)):
        u = directions(pulleys, points)
        fast, fast_time, _ = timed(lambda: tension_margin(u, LIMITS, FORCE), repeats)
        subset = u[: args.reference_points]
        reference, reference_time, _ = timed(lambda: tension_margin_reference(subset, LIMITS, FORCE))
        n_reference = len(reference.margin)
        per_point = reference_time / n_reference
        difference = np.abs(fast.margin[: n_reference] - reference.margin).max()
        print(f"{name}: {len(u)} points, {np.mean(fast.margin >= 0):.1%} feasible")
        print(f"  fast      {fast_time * 1e3:9.1f} ms  ({fast_time / len(u) * 1e6:.2f} us/point)")
        print(f"  reference {reference_time:9.1f} s   ({per_point * 1e3:.2f} ms/point, "
              f"{n_reference} points)")
        print(f"  ratio {per_point * len(u) / fast_time:.0f}x; largest |difference| "
              f"{difference:.1e} N")


if __name__ == "__main__":
    main()
