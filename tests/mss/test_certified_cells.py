"""Certified cells (mss.certified_cells): the over-reach bounds against brute force (a box's
bound is never less than how far its farthest sampled point lies from the nearest candidate),
the force classifier's shortcuts against the classifier without them, and the second look at
loose cells against an exact ball."""

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from mss.certified_cells import (FREE, FULL, LOOK_AGAIN_DEPTH, UNSURE, UNSURE_IN, _proven_free, cell_lattice, certified_cells,
                                 farthest_corner, parted_bound)
from mss.safe_force import ForceCells
from tests.mss.test_force_certificate import random_mss


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), count=st.integers(1, 12))
def test_parted_bound_holds_every_point_and_beats_one_candidate(seed, count):
    rng = np.random.default_rng(seed)
    low = rng.uniform(-1, 1, (4, 3))
    size = rng.uniform(0.01, 0.05, 3)
    candidates = low[:, None, :] + rng.uniform(-2, 3, (4, count, 3)) * size
    candidates[rng.random((4, count)) < 0.3] = np.nan  # no witness there
    bound = parted_bound(low, size, candidates)
    samples = low[:, None, :] + rng.random((4, 4000, 3)) * size  # inside and on the faces
    samples[:, :8] = low[:, None, :] + np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)]) * size
    nearest = np.nan_to_num(np.linalg.norm(samples[:, :, None] - candidates[:, None], axis=3), nan=np.inf).min(axis=2)
    assert (nearest.max(axis=1) <= bound + 1e-12).all()
    whole = farthest_corner(low[:, None, :], (low + size)[:, None, :], candidates).min(axis=1)
    assert (bound <= whole + 1e-12).all()


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 10_000), count=st.integers(3, 6), force_range=st.booleans())
def test_force_cells_skip_only_verdicts_that_cannot_hold(seed, count, force_range):
    """ForceCells leaves out the feasible radius of children of an infeasible centre: the same
    cells as the classifier told nothing of the parents (the reference)."""
    mss = random_mss(seed, count, force_range)
    lattice = cell_lattice((-1.5, -1.5, 0.5), (1.5, 1.5, 2.3), 0.1)
    cells = ForceCells(mss, lattice.finest_diagonal / 2)
    fast = certified_cells(lattice, cells.classify)
    reference = certified_cells(lattice, lambda centres, half, context: (cells.classify(centres, half, None)[0], None))
    assume(fast.kept.any() and not fast.kept.all())  # a boundary of W_f in the box
    for name in ("kept", "witness", "open_cells"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(reference, name))


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_loose_cells_are_dropped_exactly_when_clear_of_the_set(seed):
    """A ball set with an exact classifier: `_proven_free` never clears a cell the ball touches,
    and clears every cell farther from it than its finest parts' diagonal."""
    rng = np.random.default_rng(seed)
    lattice = cell_lattice([0, 0, 0], [1, 1, 1], 0.1)
    centre, radius = rng.uniform(0.2, 0.8, 3), rng.uniform(0.05, 0.3)

    def ball(centres, half, context):
        reach = np.linalg.norm(half)
        distance = np.linalg.norm(centres - centre, axis=1) - radius
        return np.where(distance > reach, FREE, np.where(distance < -reach, FULL, np.where(distance < 0, UNSURE_IN, UNSURE))).astype(np.int8), context

    cells = rng.integers(0, lattice.finest_counts, (300, 3))
    low = lattice.box_min + cells * lattice.finest_size
    gap = np.linalg.norm(np.maximum(np.maximum(low - centre, centre - low - lattice.finest_size), 0), axis=1) - radius
    free = _proven_free(lattice, cells, ball)
    assert not (free & (gap <= 0)).any()
    assert free[gap > lattice.finest_diagonal / 2**LOOK_AGAIN_DEPTH].all()
