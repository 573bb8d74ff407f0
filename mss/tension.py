"""Cable tension margin of the MSS at many positions of point D at once.

Data form: cable directions as an ``(N, m, 3)`` float array, row ``i`` of point ``k`` the unit
vector ``u_i = (P_i - D) / |P_i - D|`` from D towards pulley ``i`` (NaN where D sits on a pulley).
The structure matrix of a point is ``A = directions[k].T`` (3 x m). Forces are in newtons.

The tension margin is the optimum of the LP ``maximize t s.t. A f = (0, 0, f_z),
f_min + t <= f_i <= f_max - t``: positive inside the force-feasible workspace, negative outside,
``-inf`` where ``A f = (0, 0, f_z)`` has no solution at all. The limiting bound is the one with the
largest LP multiplier, i.e. the bound whose relaxation raises the margin fastest. (With m > 3
cables two or more bounds are tight at the optimum, so the smallest slack cannot tell them apart;
where a single bound is tight the two rules agree.)

Two implementations share one signature and result: ``tension_margin_reference`` solves the LP
per point with cvxpy/Clarabel, as the paper does; ``tension_margin`` is exact and vectorised
(closed form for 3 and 4 cables, batched HiGHS LPs for the rest).
"""

from collections.abc import Callable
from itertools import combinations
from typing import NamedTuple

import cvxpy as cp
import numpy as np
import scipy.sparse as sp
from scipy.optimize import linprog

# sqrt(sum of squared 3x3 minors of A) = s1*s2*s3, the volume spanned by unit cable directions.
# Below 1e-9 the Cramer solution would lose more than ~1e-7 of its relative accuracy (rounding
# ~eps/volume), so such points go to the LP. Unit columns make this an almost relative test:
# s1 lies in [1, sqrt(m)].
VOLUME_TOL = 1e-9
# Singular values below RANK_RTOL * s1 count as zero on the LP path.
RANK_RTOL = 1e-9
# A rank-deficient point admits A f = (0, 0, f_z) when the part of (0, 0, f_z) outside range(A)
# is at most RANGE_RTOL * f_z; otherwise its margin is -inf.
RANGE_RTOL = 1e-9
# Clarabel's defaults (1e-8) let t err by ~2e-6 relative where two cables are nearly parallel
# (a long optimal face); the oracle solves tighter.
CLARABEL_TOLERANCES = {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10}
# Points per batched LP: HiGHS time grows faster than linearly with the block count; 512-point
# LPs were fastest here (24,633 points with 5 cables: 1.9 s, against 7.6 s in one LP).
LP_CHUNK = 512


class TensionResult(NamedTuple):
    """Tension margin per point and the cable bound that limits it."""

    margin: np.ndarray  # (N,) float, newtons; -inf where no distribution exists at all
    limiting_cable: np.ndarray  # (N,) int, cable index 0..m-1; -1 where margin is -inf
    limiting_bound: np.ndarray  # (N,) int8: 0 = f_min binds, 1 = f_max binds; -1 where -inf


def tension_margin(directions, tension_limits, suspension_force) -> TensionResult:
    """Exact tension margin of all points at once, without a Python loop over points.

    directions: (N, m, 3) unit cable directions from D towards the pulleys, m >= 3.
    tension_limits: (f_min, f_max) cable tension limits in [N], 0 <= f_min < f_max.
    suspension_force: (f_z_min, f_z_max) upward force range at D in [N], 0 < f_z_min <= f_z_max;
        the margin of a range is the smaller of the margins at its two ends (it is concave in f_z).
    """
    u, f_min, f_max, forces = _checked(directions, tension_limits, suspension_force)
    return _smaller_end([_fast_margin(u, f_min, f_max, f_z) for f_z in forces])


def tension_margin_reference(
    directions, tension_limits, suspension_force, progress: Callable[[int], None] | None = None
) -> TensionResult:
    """The paper's method, one LP per point: the oracle the fast path is tested against.

    Same arguments and result as `tension_margin`, except that the margin is NaN (attribution
    -1) where Clarabel raises; an infeasible status gives -inf, any other status keeps its t.
    `progress(n_done)` is called every 100 points and at the end. One DPP problem (A and b are
    Parameters) is built per call and re-solved for every point and force end.
    """
    u, f_min, f_max, forces = _checked(directions, tension_limits, suspension_force)
    n_points, m = u.shape[:2]
    structure, wrench = cp.Parameter((3, m)), cp.Parameter(3)
    f, t = cp.Variable(m), cp.Variable()
    lower, upper = f_min + t <= f, f <= f_max - t
    problem = cp.Problem(cp.Maximize(t), [structure @ f == wrench, lower, upper])
    results = [_empty_result(n_points) for _ in forces]
    for k in range(n_points):
        if np.isfinite(u[k]).all():
            structure.value = u[k].T
            for result, f_z in zip(results, forces):
                wrench.value = np.array([0.0, 0.0, f_z])
                try:
                    problem.solve(solver=cp.CLARABEL, **CLARABEL_TOLERANCES)
                except cp.SolverError:
                    result.margin[k] = np.nan
                    continue
                if problem.status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
                    continue
                multipliers = np.concatenate([lower.dual_value, upper.dual_value])
                _store(result, k, t.value, np.argmax(multipliers), m)
        if progress is not None and ((k + 1) % 100 == 0 or k + 1 == n_points):
            progress(k + 1)
    return _smaller_end(results)


def _checked(directions, tension_limits, suspension_force):
    """Refuse bad input at the boundary; return (u, f_min, f_max, distinct forces)."""
    u = np.asarray(directions, dtype=float)
    if u.ndim != 3 or u.shape[2] != 3 or u.shape[1] < 3:
        raise ValueError(f"directions must have shape (N, m, 3) with m >= 3 cables, got {u.shape}")
    f_min, f_max = map(float, tension_limits)
    if not 0 <= f_min < f_max:
        raise ValueError(f"tension_limits must satisfy 0 <= f_min < f_max, got {tension_limits}")
    f_z_min, f_z_max = map(float, suspension_force)
    if not 0 < f_z_min <= f_z_max:
        raise ValueError(
            f"suspension_force must satisfy 0 < f_z_min <= f_z_max, got {suspension_force}"
        )
    return u, f_min, f_max, sorted({f_z_min, f_z_max})


def _empty_result(n_points: int) -> TensionResult:
    return TensionResult(
        np.full(n_points, -np.inf), np.full(n_points, -1, int), np.full(n_points, -1, np.int8)
    )


def _result(margin: np.ndarray, line: np.ndarray, m: int) -> TensionResult:
    """A result from finite margins (N,) and limiting lines (as in `_store`) of every point."""
    bound, cable = np.divmod(line, m)
    return TensionResult(margin, cable, bound.astype(np.int8))


def _store(result: TensionResult, where, margin, line, m: int) -> None:
    """Write margins and limiting lines (0..m-1 lower bounds, m..2m-1 upper bounds)."""
    finite = np.isfinite(margin)
    result.margin[where] = margin
    result.limiting_cable[where] = np.where(finite, line % m, -1)
    result.limiting_bound[where] = np.where(finite, line // m, -1)


def _smaller_end(results: list[TensionResult]) -> TensionResult:
    """Per point, the result of the force end with the smaller margin (concavity in f_z)."""
    low, *rest = results
    for high in rest:
        take = (high.margin < low.margin) | np.isnan(high.margin)  # NaN: a failed solve
        low = TensionResult(*(np.where(take, h, lo) for h, lo in zip(high, low)))
    return low


def _fast_margin(u: np.ndarray, f_min: float, f_max: float, f_z: float) -> TensionResult:
    """Closed form where m <= 4 and rank 3; the batched LP for every other finite point."""
    n_points, m = u.shape[:2]
    result = _empty_result(n_points)
    rest = np.arange(n_points)
    if m <= 4:
        with np.errstate(divide="ignore", invalid="ignore"):  # NaN or rank < 3: discarded
            f_p, null, volume = _particular_and_null(u, f_z)
            if m == 3:
                slack = np.concatenate([f_p - f_min, f_max - f_p])
                margin, line = slack.min(axis=0), slack.argmin(axis=0)
            else:
                margin, line = _null_line_margin(f_p, null, f_min, f_max)
        closed = volume > VOLUME_TOL
        if closed.all():  # the usual case: no LP, no masked copies
            return _result(margin, line, m)
        _store(result, closed, margin[closed], line[closed], m)
        rest = np.flatnonzero(~closed)
    rest = rest[np.isfinite(u[rest]).all(axis=(1, 2))]
    for start in range(0, len(rest), LP_CHUNK):
        chunk = rest[start : start + LP_CHUNK]
        margin, line = _batched_lp_margin(u[chunk], f_min, f_max, f_z)
        _store(result, chunk, margin, line, m)
    return result


def _particular_and_null(u: np.ndarray, f_z: float):
    """Minimum-norm solution of A f = (0, 0, f_z), null vector and volume, for m in (3, 4).

    Built from the 3x3 minors instead of a batched SVD (~15x slower): the minimum-norm solution
    is the average of the basic (Cramer) solutions weighted by their squared minors, and
    n_i = (-1)^i minor(A without column i) spans the null space when m = 4. Works cable-major:
    returns f_p (m, N) in [N], n (m, N) (zero when m = 3) and sqrt(sum minors^2) = s1*s2*s3 (N,).
    """
    m = u.shape[1]
    x, y, z = u.transpose(2, 1, 0)  # (m, N) strided views: a contiguous copy costs more
    xy = {(a, b): x[a] * y[b] - y[a] * x[b] for a, b in combinations(range(m), 2)}  # (u_a x u_b)_z
    weighted, null, volume2 = np.zeros(x.shape), np.zeros(x.shape), np.zeros(len(u))
    for j, k, l in combinations(range(m), 3):
        minor = z[j] * xy[k, l] - z[k] * xy[j, l] + z[l] * xy[j, k]
        weighted[j] += minor * xy[k, l]  # minor^2 times Cramer's f_j = f_z (u_k x u_l)_z / minor
        weighted[k] -= minor * xy[j, l]
        weighted[l] += minor * xy[j, k]
        volume2 += minor**2
        if m == 4:
            (left_out,) = {0, 1, 2, 3} - {j, k, l}
            null[left_out] = (-1) ** left_out * minor
    return f_z * weighted / volume2, null, np.sqrt(volume2)


def _null_line_margin(f_p: np.ndarray, null: np.ndarray, f_min: float, f_max: float):
    """Exact margin over f = f_p + lambda n (m = 4): max over lambda of the lowest of 2m lines.

    f_p, null: (m, N) cable-major. Cable i gives the slack lines f_p,i + lambda n_i - f_min and
    f_max - f_p,i - lambda n_i, one rising and one falling at slope |n_i|, with intercepts
    half +- excess_i (half = (f_max - f_min) / 2). By LP duality the maximum of their lower
    envelope is the minimum, over pairs of one rising and one falling line, of the height where
    they cross: the average of the two intercepts weighted by the other line's |slope|. Those
    weights are the LP multipliers, so the limiting line is the one whose partner is steeper.
    Flooring |n_i| at 1e-300 makes flat lines (n_i = 0) ordinary pairs at weight ~1 (every pair
    is dual feasible, so none undercuts the optimum). Returns the margin (N,) in [N] and the
    limiting line index as in `_store`.
    """
    m, n_points = null.shape
    sign = np.copysign(1.0, null)  # +1: the rising line is the f_min slack
    excess = (f_p - (f_max + f_min) / 2) * sign
    slope = np.maximum(np.abs(null), 1e-300)
    # Pair (i, k) and its mirror (k, i) drop by d and -d: only unordered pairs are needed, and
    # a pair of one cable's own two lines drops by 0 (the bound t <= half).
    pairs = list(combinations(range(m), 2))
    signed = np.empty((len(pairs), n_points))
    best, largest = np.zeros(n_points, dtype=np.int64), np.full(n_points, -1.0)
    for row, (i, k) in enumerate(pairs):  # running argmax of |d| (argmax over axis 0 is slow)
        np.divide(excess[i] * slope[k] - excess[k] * slope[i], slope[i] + slope[k], out=signed[row])
        size = np.abs(signed[row])
        larger = size > largest
        best[larger] = row
        np.maximum(largest, size, out=largest)
    points = np.arange(n_points)
    d = np.take(signed, best * n_points + points)
    first, second = np.take(np.array(pairs).T, best, axis=1)
    # d > 0: (second rising, first falling) is the lower crossing; else (first rising, second falling)
    positive = d > 0
    rise = np.where(positive, second, first) * n_points + points
    fall = np.where(positive, first, second) * n_points + points
    rise_limits = np.take(slope, fall) >= np.take(slope, rise)
    line = np.where(rise_limits, rise, fall)  # flat index of the limiting cable's (i, k)
    upper_binds = np.take(sign, line) * np.where(rise_limits, -1.0, 1.0) > 0
    return (f_max - f_min) / 2 - np.abs(d), upper_binds * m + line // n_points


def _batched_lp_margin(u: np.ndarray, f_min: float, f_max: float, f_z: float):
    """Exact margin for any m and rank: one block-diagonal HiGHS LP maximising the sum of t's.

    The blocks share no variable, so the sum's optimum is every point's own optimum. Each block's
    equalities are A f = b projected on range(A) through an SVD (rows V_r^T f = S_r^-1 U_r^T b,
    r = rank), so every block is feasible and bounded (2t <= f_max - f_min) and one bad point
    cannot make the whole LP infeasible. Points with b outside range(A) get -inf with no solve.
    Used for m >= 5 and for the rare rank-deficient points with 3 or 4 cables.
    """
    n_points, m = u.shape[:2]
    margin, line = np.full(n_points, -np.inf), np.zeros(n_points, int)
    left, sigma, right_t = np.linalg.svd(u.transpose(0, 2, 1), full_matrices=False)
    b_coords = f_z * left[:, 2, :]  # U^T (0, 0, f_z)
    kept = sigma > RANK_RTOL * sigma[:, :1]
    outside = np.linalg.norm(np.where(kept, 0.0, b_coords), axis=1)
    solvable = outside <= RANGE_RTOL * f_z
    n_lp = int(solvable.sum())
    if n_lp == 0:
        return margin, line
    n_var = m + 1  # f_1..f_m, t per block
    point, row = np.nonzero(kept[solvable])  # one equality per kept singular value
    eq_rows, f_cols = np.repeat(np.arange(len(point)), m), point[:, None] * n_var + np.arange(m)
    a_eq = sp.csr_array((right_t[solvable][point, row].ravel(), (eq_rows, f_cols.ravel())),
                        shape=(len(point), n_lp * n_var))
    b_eq = b_coords[solvable][point, row] / sigma[solvable][point, row]
    # Rows per block: f_min + t <= f_i as -f_i + t <= -f_min, then f_i + t <= f_max.
    block = np.repeat(np.arange(n_lp), 2 * m)
    f_col = block * n_var + np.tile(np.arange(m), 2 * n_lp)
    sign = np.tile(np.repeat([-1.0, 1.0], m), n_lp)
    ub_rows = np.arange(2 * m * n_lp)
    a_ub = sp.csr_array(
        (np.concatenate([sign, np.ones_like(sign)]),
         (np.concatenate([ub_rows, ub_rows]), np.concatenate([f_col, block * n_var + m]))),
        shape=(2 * m * n_lp, n_lp * n_var),
    )
    b_ub = np.tile(np.repeat([-f_min, f_max], m), n_lp)
    cost = np.zeros(n_lp * n_var)
    cost[m::n_var] = -1.0
    solution = linprog(cost, A_ub=a_ub, b_ub=b_ub, A_eq=a_eq, b_eq=b_eq, bounds=(None, None),
                       method="highs")
    if solution.status != 0:
        raise RuntimeError(f"HiGHS failed on the batched tension-margin LP: {solution.message}")
    margin[solvable] = solution.x[m::n_var]
    line[solvable] = np.argmax(-solution.ineqlin.marginals.reshape(n_lp, 2 * m), axis=1)
    return margin, line
