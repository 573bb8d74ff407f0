"""`check-path` on a long path: the fast path against the per-move reference, and its projected time for 10^6 rows.

    python experiments/bench_check_path.py [--rows 100000] [--reference-moves 1000] [--step 0.002]

The path: D on loops around the bundled lab's centre (radius 1.5 m, 2.3-2.5 m high, above the
satellite: feasible, so every move is checked), rows `--step` metres apart (2 mm: a 1 kHz
trajectory at 2 m/s). In one run: the reference (`check_path_reference`) and the fast path
(`check_path`) on the first `--reference-moves` moves, with the same verdict asserted, then the
fast path on all `--rows` rows; the time for 10^6 rows is projected linearly from that.
"""

import argparse
import time
from pathlib import Path

import numpy as np

from mss import load_scene
from mss.path_check import check_path, check_path_reference
from mss.path_proofs import cleared_moves

SCENE = Path(__file__).resolve().parents[1] / "scenes" / "oos_lab" / "scene.yaml"
RADIUS = 1.5  # [m]


def loop_path(rows: int, step: float) -> np.ndarray:
    """(rows, 3) positions of D on loops around the lab's centre, `step` metres apart."""
    turn = np.arange(rows) * step / RADIUS
    return np.c_[2.75 + RADIUS * np.cos(turn), 2.5 + RADIUS * np.sin(turn), 2.4 + 0.1 * np.sin(2 * turn)]


def timed(check, scene, points):
    start = time.perf_counter()
    result = check(scene, points)
    return result, time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=100_000)
    parser.add_argument("--reference-moves", type=int, default=1000)
    parser.add_argument("--step", type=float, default=0.002, help="[m] between rows")
    args = parser.parse_args()
    scene = load_scene(SCENE)
    points = loop_path(args.rows, args.step)
    prefix = points[: args.reference_moves + 1]
    check_path(scene, prefix[:3])  # build the meshes' structures outside the timings
    reference, reference_s = timed(check_path_reference, scene, prefix)
    fast, fast_s = timed(check_path, scene, prefix)
    assert fast == reference, (fast, reference)
    print(f"bundled lab, loop path, rows {args.step * 1000:g} mm apart; {len(prefix) - 1} moves, feasible: {fast.feasible}")
    print(f"reference {reference_s:.2f} s ({reference_s / (len(prefix) - 1) * 1e3:.3f} ms/move), "
          f"fast {fast_s:.3f} s ({fast_s / (len(prefix) - 1) * 1e6:.1f} us/move): ratio {reference_s / fast_s:.1f}x")
    whole, whole_s = timed(check_path, scene, points)
    left = int((~cleared_moves(scene, points[:-1], points[1:])).sum())
    per_move = whole_s / (len(points) - 1)
    print(f"fast on {len(points) - 1} moves: {whole_s:.1f} s ({per_move * 1e6:.1f} us/move), feasible: {whole.feasible}, "
          f"{left} moves left to the per-move check; projected for 10^6 rows: {per_move * 1e6:.0f} s "
          f"(reference: {reference_s / (len(prefix) - 1) * 1e6 / 60:.0f} min)")


if __name__ == "__main__":
    main()
