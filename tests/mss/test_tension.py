"""Tests of mss.tension: a hand case, fast path against reference LP, attribution, ranges."""

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from mss import tension
from mss.tension import tension_margin, tension_margin_reference

HALF_SIDE, HEIGHT = 2.0, 3.5
SQUARE = [(HALF_SIDE, HALF_SIDE, HEIGHT), (-HALF_SIDE, HALF_SIDE, HEIGHT),
          (-HALF_SIDE, -HALF_SIDE, HEIGHT), (HALF_SIDE, -HALF_SIDE, HEIGHT)]


def directions_to(pulleys, points) -> np.ndarray:
    """(N, m, 3) unit directions from each point towards each pulley (NaN on a pulley)."""
    cables = np.asarray(pulleys, float)[None] - np.asarray(points, float)[:, None]
    with np.errstate(invalid="ignore", divide="ignore"):
        return cables / np.linalg.norm(cables, axis=2, keepdims=True)


def on_axis(depth) -> np.ndarray:
    """Points on the square's centre line, `depth` [m] below the pulleys."""
    depth = np.asarray(depth, float)
    return np.column_stack([np.zeros_like(depth), np.zeros_like(depth), HEIGHT - depth])


def symmetric_margin(depth, limits, f_z):
    """Closed form: every cable carries f_z / (4 sin(elevation)) at the symmetric optimum."""
    sin_elevation = depth / np.hypot(np.sqrt(2) * HALF_SIDE, depth)
    tension = f_z / (4 * sin_elevation)
    return np.minimum(tension - limits[0], limits[1] - tension)


def test_symmetric_square_margin_is_the_symmetric_distribution():
    # The null space is (1, -1, 1, -1): moving along it raises two cables and lowers two, so
    # the symmetric distribution is the optimum and the margin is its closed form.
    depth, limits, f_z = np.linspace(0.05, 8.0, 80), (150.0, 800.0), 500.0
    expected = symmetric_margin(depth, limits, f_z)
    fast = tension_margin(directions_to(SQUARE, on_axis(depth)), limits, (f_z, f_z))
    np.testing.assert_allclose(fast.margin, expected, rtol=1e-12, atol=1e-9)
    reference = tension_margin_reference(directions_to(SQUARE, on_axis(depth[::8])), limits,
                                         (f_z, f_z))
    np.testing.assert_allclose(reference.margin, expected[::8], rtol=1e-7, atol=1e-5)


@pytest.mark.parametrize("binding", [0, 1])
def test_symmetric_square_feasibility_boundary(binding):
    # Feasible iff f_z / (4 f_max) <= sin(elevation) <= f_z / (4 f_min): solve for the depth at
    # each end and step just across it.
    limits, f_z = (150.0, 800.0), 500.0
    sin_edge = f_z / (4 * limits[binding])
    edge = sin_edge * np.sqrt(2) * HALF_SIDE / np.sqrt(1 - sin_edge**2)
    toward_feasible = 1 - 1e-4 if binding == 0 else 1 + 1e-4  # f_min binds far below
    depth = edge * np.array([1.0, toward_feasible, 1 / toward_feasible])
    result = tension_margin(directions_to(SQUARE, on_axis(depth)), limits, (f_z, f_z))
    assert abs(result.margin[0]) < 1e-9
    assert result.margin[1] > 1e-3 and result.margin[2] < -1e-3
    assert (result.limiting_bound == binding).all()


def test_point_on_a_pulley_has_no_distribution():
    points = [SQUARE[1], (0.1, 0.2, 1.0)]
    for solve in (tension_margin, tension_margin_reference):
        result = solve(directions_to(SQUARE, points), (50.0, 800.0), (500.0, 500.0))
        assert result.margin[0] == -np.inf and np.isfinite(result.margin[1])
        assert result.limiting_cable[0] == -1 and result.limiting_bound[0] == -1
        assert result.limiting_bound.dtype == np.int8


def test_bad_input_is_refused():
    good = directions_to(SQUARE, [(0.0, 0.0, 1.0)])
    with pytest.raises(ValueError, match="m >= 3"):
        tension_margin(good[:, :2], (50.0, 800.0), (500.0, 500.0))
    with pytest.raises(ValueError, match="f_min < f_max"):
        tension_margin(good, (800.0, 50.0), (500.0, 500.0))
    with pytest.raises(ValueError, match="f_z_min <= f_z_max"):
        tension_margin_reference(good, (50.0, 800.0), (600.0, 500.0))


def test_reference_reports_progress():
    done = []
    points = np.column_stack([np.zeros(250), np.zeros(250), np.linspace(0.0, 3.0, 250)])
    tension_margin_reference(directions_to(SQUARE, points), (50.0, 800.0), (500.0, 500.0),
                             progress=done.append)
    assert done == [100, 200, 250]


@pytest.mark.parametrize("m", [5, 6])
def test_more_cables_need_no_lp_and_agree_with_the_batched_lp(m, monkeypatch):
    # Lab pulleys give rank 3 at every point below them: the closed form serves all of them, over
    # more than one block, and matches the exact HiGHS LP that served m > 4 before (range ends).
    pulleys = [*SQUARE, (0.3, 0.1, HEIGHT + 0.2), (0.0, -HALF_SIDE, HEIGHT - 0.1)][:m]
    points = np.random.default_rng(m).uniform((-1.9, -1.9, 0.0), (1.9, 1.9, 3.3),
                                              (tension.POINTS_PER_BLOCK + 300, 3))
    directions, limits, forces = directions_to(pulleys, points), (50.0, 800.0), (300.0, 700.0)
    batched_lp = tension._batched_lp_margin
    ends = [np.concatenate([batched_lp(directions[s : s + 512], *limits, f_z)[0]
                            for s in range(0, len(points), 512)]) for f_z in forces]
    monkeypatch.setattr(tension, "_batched_lp_margin", lambda *args: pytest.fail("LP called"))
    fast = tension_margin(directions, limits, forces)
    np.testing.assert_allclose(fast.margin, np.minimum(*ends), rtol=1e-9, atol=1e-7)
    assert 0.2 < np.mean(fast.margin >= 0) < 0.95  # both signs are tested


# --- random scenes -----------------------------------------------------------------------------

def centimetres(lowest, highest):
    """Lab coordinates in [m] to the centimetre: equal or at least 1 cm apart, so a degenerate
    scene is exactly degenerate. (Nearly degenerate ones, 1e-11 m off, are ill-posed: the exact
    margin jumps there, and the two paths may rightly disagree.)"""
    return st.integers(round(lowest * 100), round(highest * 100)).map(lambda c: c / 100)


coordinate, pulley_height, point_height = centimetres(-4, 4), centimetres(2, 4), centimetres(-1, 5)


@st.composite
def scenes(draw, kinds=("lab", "general", "level", "vertical_plane", "flat_triplet",
                        "collinear_pair")):
    """(directions, limits, force range) of 6 points. A lab has pulleys near the corners of a
    square with D below and inside it (mostly feasible); the kinds other than lab and general are
    degenerate: D level with all pulleys (coplanar) or above them, pulleys and D in one vertical
    plane (rank 2), D coplanar with three pulleys (a null-space component is zero), D on the line
    through two pulleys (two cables parallel or opposite up to rounding: u_0 x u_1 is noise).
    Pulleys stay 0.1 m apart and D 0.05 m off them, as in a lab."""
    m = draw(st.sampled_from([3, 4, 5, 6]))
    kind = draw(st.sampled_from(kinds))
    pair = st.tuples(coordinate, coordinate)
    n_points = 6
    if kind == "lab":
        corners = [(1, 1), (-1, 1), (-1, -1), (1, -1)] * 2
        jitter = centimetres(-0.5, 0.5)
        pulleys = [(3 * cx + draw(jitter), 3 * cy + draw(jitter), draw(pulley_height) + 1)
                   for cx, cy in corners[:m]]
        inside = centimetres(-2.5, 2.5)
        points = [(draw(inside), draw(inside), draw(centimetres(0, 3))) for _ in range(n_points)]
    elif kind == "general":
        pulleys = [(*draw(pair), draw(pulley_height)) for _ in range(m)]
        points = [(*draw(pair), draw(point_height)) for _ in range(n_points)]
    elif kind == "level":
        height = draw(pulley_height)
        pulleys = [(*draw(pair), height) for _ in range(m)]
        above = st.sampled_from([0.0, 0.0, 0.5, draw(centimetres(-3, 1))])
        points = [(*draw(pair), height + draw(above)) for _ in range(n_points)]
    elif kind == "vertical_plane":
        y = draw(coordinate)
        pulleys = [(draw(coordinate), y, draw(pulley_height)) for _ in range(m)]
        points = [(draw(coordinate), y, draw(point_height)) for _ in range(n_points)]
    elif kind == "collinear_pair":  # D beyond pulley 0 on the line from pulley 1, or between them
        start = np.array([*draw(pair), draw(pulley_height)])
        step = np.array([draw(centimetres(-1, 1)), draw(centimetres(-1, 1)),
                         draw(centimetres(0.1, 1))])
        pulleys = [start, start + step]
        pulleys += [(*draw(pair), draw(pulley_height)) for _ in range(m - 2)]
        along = st.sampled_from([-3.0, -2.0, -1.0, -0.5, 0.5])
        points = [start + draw(along) * step for _ in range(n_points)]
    else:  # flat_triplet: pulleys 0-2 and every D on one tilted plane through (0, 0, 3)
        tilt = np.array([*draw(pair), 4.0]) / 4.0
        across = np.array([-tilt[1], tilt[0], 0.0]) if tilt[:2].any() else np.array([1.0, 0, 0])

        def on_plane(lowest, highest):
            a, b = draw(centimetres(-3, 3)), draw(centimetres(lowest, highest))
            return np.array([0.0, 0.0, 3.0]) + a * across + b * tilt

        pulleys = [on_plane(-0.5, 0.5) for _ in range(3)]
        pulleys += [(*draw(pair), draw(pulley_height)) for _ in range(m - 3)]
        points = [on_plane(-4, 0) for _ in range(n_points)]
    pulleys, points = np.array(pulleys, float), np.array(points, float)
    apart = np.linalg.norm(pulleys[:, None] - pulleys[None], axis=2)[np.triu_indices(m, 1)]
    assume(apart.min() >= 0.1)  # a lab's pulleys are distinct and D keeps off them
    assume(np.linalg.norm(points[:, None] - pulleys[None], axis=2).min() >= 0.05)
    f_min = draw(st.floats(0.0, 300.0))
    f_max = f_min + draw(st.floats(100.0, 1500.0))
    f_z = draw(st.floats(50.0, 1000.0))
    f_z_max = f_z + draw(st.sampled_from([0.0, draw(st.floats(0.0, 800.0))]))
    return directions_to(pulleys, points), (f_min, f_max), (f_z, f_z_max)


def assert_margins_agree(fast, reference):
    """Finite margins agree within 1e-6 relative + 1e-4 N, so their signs agree wherever
    |margin| > 1e-3 N. -inf on one side only is accepted where the other side needs tensions
    beyond 1e6 N (the reference's solver calls such points infeasible within its tolerances)."""
    fast_none, reference_none = np.isneginf(fast), np.isneginf(reference)
    one_sided = fast_none != reference_none
    assert (np.where(fast_none, reference, fast)[one_sided] < -1e6).all()
    finite = ~fast_none & ~reference_none
    np.testing.assert_allclose(fast[finite], reference[finite], rtol=1e-6, atol=1e-4)
    clear = finite & (np.abs(reference) > 1e-3)
    assert (np.sign(fast[clear]) == np.sign(reference[clear])).all()


@settings(max_examples=100, deadline=None)
@given(scenes())
def test_fast_agrees_with_reference(scene):
    assert_margins_agree(tension_margin(*scene).margin, tension_margin_reference(*scene).margin)


def unique_limit(rows, limits, f_z):
    """(cable, bound) of a point whose LP optimum is unique and non-degenerate, else None.

    An independent HiGHS solve: at a non-degenerate vertex exactly m + 1 - rank bounds are
    tight; the next slack must exceed 1e-3 N and the largest multiplier the second by 1e-2.
    """
    (f_min, f_max), m = limits, len(rows)
    cost = np.zeros(m + 1)
    cost[m] = -1.0
    a_ub = np.block([[-np.eye(m), np.ones((m, 1))], [np.eye(m), np.ones((m, 1))]])
    b_ub = np.r_[np.full(m, -f_min), np.full(m, f_max)]
    a_eq = np.c_[rows.T, np.zeros(3)]
    solution = linprog(cost, A_ub=a_ub, b_ub=b_ub, A_eq=a_eq, b_eq=[0.0, 0.0, f_z],
                       bounds=(None, None), method="highs")
    if solution.status != 0:
        return None
    n_tight = m + 1 - np.linalg.matrix_rank(rows.T, tol=1e-9)
    slack, multipliers = np.sort(solution.ineqlin.residual), np.sort(-solution.ineqlin.marginals)
    if slack[n_tight] <= 1e-3 or multipliers[-1] - multipliers[-2] <= 1e-2:
        return None
    line = np.argmax(-solution.ineqlin.marginals)
    return line % m, line // m


@settings(max_examples=60, deadline=None)
@given(scenes())
def test_attribution_agrees_where_the_optimum_is_unique(scene):
    directions, limits, (f_z, _) = scene
    single = (directions, limits, (f_z, f_z))
    fast, reference = tension_margin(*single), tension_margin_reference(*single)
    for k, rows in enumerate(directions):
        if not np.isfinite(rows).all() or (limit := unique_limit(rows, limits, f_z)) is None:
            continue
        assert (fast.limiting_cable[k], fast.limiting_bound[k]) == limit
        assert (reference.limiting_cable[k], reference.limiting_bound[k]) == limit


@settings(max_examples=40, deadline=None)
@given(scenes(kinds=("lab", "general", "vertical_plane", "flat_triplet")),
       st.floats(1.0, 800.0))
def test_range_margin_is_the_smaller_end_and_bounds_the_interior(scene, width):
    directions, limits, (f_z, _) = scene
    ends = [tension_margin(directions, limits, (f, f)) for f in (f_z, f_z + width)]
    whole = tension_margin(directions, limits, (f_z, f_z + width))
    smaller = np.argmin([ends[0].margin, ends[1].margin], axis=0)  # ties: the lower end
    for field, both in zip(whole, zip(*ends)):
        np.testing.assert_array_equal(field, np.choose(smaller, both))
    # Brute force over the interior: the margin is concave in f_z, so never below its ends.
    inside = np.array([tension_margin(directions, limits, (f, f)).margin
                       for f in np.linspace(f_z, f_z + width, 41)])
    finite = np.isfinite(whole.margin)
    tolerance = 1e-9 * (1 + np.abs(inside[:, finite]))
    assert (inside[:, finite] >= whole.margin[finite] - tolerance).all()
    chords = (inside[:-2] + inside[2:]) / 2  # concavity: each midpoint above its chord
    assert (inside[1:-1, finite] >= chords[:, finite] - tolerance[1:-1]).all()
