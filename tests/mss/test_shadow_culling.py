"""Shadow culling: every piece left out lies in the shadow of a piece that is kept (checked by an
independent linear programme: the segment from the pulley to the point meets the kept piece)."""

import numpy as np
from hypothesis import given, settings, strategies as st
from scipy.optimize import linprog

from mss.shadow_culling import occluded


def in_shadow(point, piece, pulley) -> bool:
    """Is there y in hull(piece) on the segment pulley -> point? (a feasibility LP in s and the
    convex weights: pulley + s (point - pulley) = piece^T w, sum w = 1, w >= 0, 0 <= s <= 1)."""
    k = len(piece)
    equality = np.zeros((4, k + 1))
    equality[:3, :k] = piece.T
    equality[:3, k] = -(point - pulley)
    equality[3, :k] = 1.0
    result = linprog(np.zeros(k + 1), A_eq=equality, b_eq=np.append(pulley, 1.0), bounds=[(0, None)] * k + [(0, 1)], method="highs")
    return result.status == 0


@st.composite
def scenes(draw):
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    pulley = np.array([0.0, 0.0, 3.0])
    pieces = []
    for _ in range(draw(st.integers(1, 4))):  # a big piece, and smaller ones behind it along rays from the pulley
        centre = rng.uniform([-1, -1, 1.5], [1, 1, 2.2])
        pieces.append(centre + rng.uniform(-0.3, 0.3, (10, 3)))
        for _ in range(3):
            behind = pulley + rng.uniform(1.2, 2.0) * (centre - pulley) + rng.normal(0, 0.1, 3)
            pieces.append(behind + rng.uniform(-0.08, 0.08, (int(rng.integers(3, 8)), 3)))
    convex = rng.random(len(pieces)) < 0.8
    return pulley, pieces, convex, rng


@settings(max_examples=12, deadline=None)
@given(scenes())
def test_every_left_out_piece_lies_in_the_shadow_of_a_kept_one(scene):
    pulley, pieces, convex, rng = scene
    hidden = occluded(pieces, convex, pulley)
    kept = [p for p, h, c in zip(pieces, hidden, convex) if not h and c]
    for piece in (p for p, h in zip(pieces, hidden) if h):
        points = np.vstack([piece, rng.dirichlet(np.ones(len(piece)), 2) @ piece])
        assert any(all(in_shadow(point, occluder, pulley) for point in points) for occluder in kept)


def test_pieces_behind_a_big_one_are_left_out():
    pulley = np.array([0.0, 0.0, 3.0])
    slab = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (1.9, 2.0)])
    below = np.array([[x, y, z] for x in (-0.2, 0.2) for y in (-0.2, 0.2) for z in (0.5, 0.8)])
    beside = below + [3.0, 0.0, 0.0]
    hidden = occluded([slab, below, beside], np.array([True, True, True]), pulley)
    np.testing.assert_array_equal(hidden, [False, True, False])
