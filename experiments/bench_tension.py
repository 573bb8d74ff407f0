"""Time the fast and the reference tension margin on random points below the lab's pulleys.

Run: python experiments/bench_tension.py [--points 24000] [--rounds 50] [--lp-points 2000]
    [--reference-points 1000]
For 4, 5 and 6 cables, one suspension force and a range of them, prints in one run: the fast
path's time per point and its ratio to 4 cables with the same force, how many points needed
the LP fallback, and the per-point time of the batched HiGHS LP (what served more than 4 cables
before) and of the per-point cvxpy/Clarabel reference, each as a ratio to the fast path, with
the largest margin difference from the reference. The fast cases are timed in interleaved
rounds (the fastest call of each counts), so that load from other jobs on the machine shifts
them alike.
"""

import argparse

import numpy as np

from mss.kinematics import cables
from mss.tension import (LP_CHUNK, VOLUME_TOL, _batched_lp_margin, _dual_margins,
                         tension_margin, tension_margin_reference)
from mss.timing import timed

# The bundled lab's four corner pulleys, then one above the middle and one above a wall.
PULLEYS = np.array([(-0.5, -0.5, 3.5), (6.0, -0.5, 3.5), (6.0, 5.5, 3.5), (-0.5, 5.5, 3.5),
                    (2.75, 2.5, 3.6), (2.75, -0.5, 3.4)])
BOX = np.array([(0.0, 0.0, 0.5), (5.5, 5.0, 3.0)])  # lower and upper corner [m]
LIMITS = (50.0, 800.0)  # [N]
FORCES = {"f_z 500 N": (500.0, 500.0), "f_z 300-700 N": (300.0, 700.0)}
CABLES = (4, 5, 6)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--points", type=int, default=24_000)
    parser.add_argument("--rounds", type=int, default=50)
    parser.add_argument("--lp-points", type=int, default=2_000)
    parser.add_argument("--reference-points", type=int, default=1_000)
    args = parser.parse_args()
    points = np.random.default_rng(0).uniform(BOX[0], BOX[1], (args.points, 3))
    directions = {m: cables(PULLEYS[:m], points).directions for m in CABLES}
    cases = [(name, force, m) for name, force in FORCES.items() for m in CABLES]
    fastest = dict.fromkeys(cases, np.inf)
    for _ in range(args.rounds):
        for name, force, m in cases:
            _, seconds, _ = timed(lambda: tension_margin(directions[m], LIMITS, force))
            fastest[name, force, m] = min(fastest[name, force, m], seconds)
    print(f"{args.points} random points; fast: fastest of {args.rounds} interleaved rounds; "
          f"batched LP on {args.lp_points} points, reference on {args.reference_points}")
    print(f"{'force':>14} {'cables':>6} {'feasible':>8} {'fast us/pt':>10} {'vs 4 cables':>11} "
          f"{'LP points':>9} {'LP/fast':>8} {'reference/fast':>14} {'max |diff| N':>12}")
    for name, force, m in cases:
        u, ends = directions[m], sorted(set(force))
        per_point = fastest[name, force, m] / len(u)
        fast = tension_margin(u, LIMITS, force)
        lp_points = int(np.sum(~(_dual_margins(u, *LIMITS, ends)[2] > VOLUME_TOL)))
        subset = u[: args.lp_points]
        _, lp_time, _ = timed(lambda: [_batched_lp_margin(subset[s : s + LP_CHUNK], *LIMITS, f_z)
                                       for f_z in ends for s in range(0, len(subset), LP_CHUNK)])
        subset = u[: args.reference_points]
        reference, reference_time, _ = timed(
            lambda: tension_margin_reference(subset, LIMITS, force))
        difference = np.abs(fast.margin[: len(subset)] - reference.margin).max()
        four_cables = fastest[name, force, CABLES[0]] / len(u)
        print(f"{name:>14} {m:>6} {np.mean(fast.margin >= 0):>8.1%} {per_point * 1e6:>10.3f} "
              f"{per_point / four_cables:>10.2f}x {lp_points:>9} "
              f"{lp_time / args.lp_points / per_point:>7.0f}x "
              f"{reference_time / len(subset) / per_point:>13.0f}x {difference:>12.1e}")


if __name__ == "__main__":
    main()
