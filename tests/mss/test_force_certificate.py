"""The certified force radii (mss.force_certificate) on random MSS of 3 to 6 cables with an f_z
range: every D inside a feasible ball is force-feasible and every D inside an infeasible ball is
not (by the fast margin, which is tested against the per-point LP in test_tension, and by the LP
itself on a few); the radii are near the true distance where the cells need them."""

from types import SimpleNamespace

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from mss.conditions import MARGIN_TOLERANCE
from mss.force_certificate import force_radii, smallest_eigenvalue
from mss.kinematics import cables
from mss.tension import tension_margin, tension_margin_reference


def random_mss(seed: int, count: int, force_range: bool):
    rng = np.random.default_rng(seed)
    angles = np.sort(rng.uniform(0, 2 * np.pi, count)) if count > 3 else np.array([0.3, 2.4, 4.4])
    radius = rng.uniform(2.0, 4.0)
    pulleys = np.stack([radius * np.cos(angles), radius * np.sin(angles), rng.uniform(2.8, 3.6, count)], axis=1)
    f_z = float(rng.uniform(300, 900))
    return SimpleNamespace(
        pulley_positions=pulleys,
        tension_limits=(float(rng.uniform(0, 80)), float(rng.uniform(600, 1200))),
        suspension_force_range=(f_z, f_z + float(rng.uniform(50, 300))) if force_range else (f_z, f_z),
    )


def margins(mss, points):
    _, u = cables(mss.pulley_positions, points)
    return tension_margin(u, mss.tension_limits, mss.suspension_force_range).margin


def certified_positions(seed: int, count: int, force_range: bool, stream: int, size: int):
    """A random MSS, a generator of stream `stream`, `size` random D positions and their radii."""
    mss = random_mss(seed, count, force_range)
    rng = np.random.default_rng(seed + stream)
    points = rng.uniform((-2.5, -2.5, 0.2), (2.5, 2.5, 2.6), size=(size, 3))
    return mss, rng, points, force_radii(mss, points)


def ball_samples(rng, centres, radii, count):
    """`count` points in each closed ball (on its sphere and inside), (N * count, 3)."""
    directions = rng.normal(size=(len(centres), count, 3))
    directions /= np.linalg.norm(directions, axis=2, keepdims=True)
    scale = np.concatenate([np.ones((len(centres), count // 2)), rng.random((len(centres), count - count // 2))], axis=1)
    return (centres[:, None, :] + (radii[:, None] * scale)[:, :, None] * directions).reshape(-1, 3)


@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 10_000), count=st.integers(3, 6), force_range=st.booleans())
def test_every_position_in_a_certified_ball_keeps_its_verdict(seed, count, force_range):
    mss, rng, points, radii = certified_positions(seed, count, force_range, 1, 3000)
    np.testing.assert_allclose(radii.margin, margins(mss, points), rtol=0, atol=1e-9)
    feasible = radii.margin >= 0
    assert ((radii.feasible_radius > 0) <= feasible).all() and ((radii.infeasible_radius > 0) <= (radii.margin < -MARGIN_TOLERANCE)).all()
    for radius, want_feasible in ((radii.feasible_radius, True), (radii.infeasible_radius, False)):
        rows = np.flatnonzero(radius > 0)[:300]
        if len(rows) == 0:
            continue
        shells = ball_samples(rng, points[rows], radius[rows], 16)
        verdict = margins(mss, shells) >= -MARGIN_TOLERANCE
        assert (verdict == want_feasible).all(), f"{int((verdict != want_feasible).sum())} of {len(shells)} wrong"
    rows = np.flatnonzero(radii.feasible_radius > 0)[:4]
    if len(rows):  # the per-point LP agrees on a few of the hardest: on the spheres
        shells = ball_samples(rng, points[rows], radii.feasible_radius[rows], 2)
        _, u = cables(mss.pulley_positions, shells)
        assert (tension_margin_reference(u, mss.tension_limits, mss.suspension_force_range).margin >= -1e-7).all()


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 10_000), count=st.integers(3, 6), force_range=st.booleans())
def test_radii_near_the_boundary_are_within_a_small_factor_of_the_distance(seed, count, force_range):
    mss, rng, points, radii = certified_positions(seed, count, force_range, 2, 20000)
    near = np.flatnonzero((radii.feasible_radius > 0.002) & (radii.feasible_radius < 0.02))[:200]
    if len(near) < 20:
        return
    direction = -radii.gradient[near] / np.linalg.norm(radii.gradient[near], axis=1)[:, None]
    steps = np.linspace(0, 0.2, 801)
    probes = points[near, None, :] + steps[None, :, None] * direction[:, None, :]
    infeasible = (margins(mss, probes.reshape(-1, 3)) < -MARGIN_TOLERANCE).reshape(len(near), -1)
    reached = infeasible.any(axis=1)
    distance = steps[infeasible.argmax(axis=1)][reached]  # along -gradient: at least the true distance
    ratio = distance / radii.feasible_radius[near][reached]
    assert (ratio >= 1 - 1e-6).all()  # the ball is certified
    assert np.median(ratio) < 1.6  # and tight where the cells need it (typically 1.05-1.2; the old bound: about 4)


def test_unit_directions_move_by_their_first_order_term_and_a_bounded_rest():
    rng = np.random.default_rng(5)
    pulley = np.zeros(3)
    centres = rng.normal(size=(5000, 3))
    length = np.linalg.norm(centres, axis=1)
    moves = rng.normal(size=(5000, 3))
    moves *= (rng.random(5000) * length / 2 / np.linalg.norm(moves, axis=1))[:, None]  # |move| <= l / 2
    u = (pulley - centres) / length[:, None]
    moved = pulley - centres - moves
    u_moved = moved / np.linalg.norm(moved, axis=1)[:, None]
    first_order = -(moves - (moves * u).sum(axis=1)[:, None] * u) / length[:, None]
    h = np.linalg.norm(moves, axis=1)
    assert (np.linalg.norm(u_moved - u - first_order, axis=1) <= 4 * h**2 / length**2 + 1e-12).all()
    assert (np.linalg.norm(u_moved - u, axis=1) <= 2 * h / length + 1e-12).all()


def test_smallest_eigenvalue_matches_numpy():
    matrices = np.random.default_rng(0).normal(size=(500, 3, 3))
    matrices = matrices + matrices.transpose(0, 2, 1)
    values = smallest_eigenvalue(*(matrices[:, i, j] for i, j in ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))))
    np.testing.assert_allclose(values, np.linalg.eigvalsh(matrices)[:, 0], atol=1e-9)
