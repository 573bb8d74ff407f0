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
(the LP's dual in closed form, a maximum over cable pairs, wherever A has rank 3; batched HiGHS
LPs only for the rare rank-deficient or near-singular points).
"""

from collections.abc import Callable
from itertools import combinations
from typing import NamedTuple

import cvxpy as cp
import numpy as np
import scipy.sparse as sp
from scipy.optimize import linprog

# sqrt(sum of squared 3x3 minors of A) = s1*s2*s3, the volume spanned by unit cable directions.
# Below 1e-9 the closed form's ratios would lose more than ~1e-6 of their relative accuracy
# (rounding ~eps/s3 and s3 >= volume/m), so such points go to the LP. Unit columns make this an
# almost relative test: s1 lies in [1, sqrt(m)].
VOLUME_TOL = 1e-9
# Singular values below RANK_RTOL * s1 count as zero on the LP path.
RANK_RTOL = 1e-9
# A rank-deficient point admits A f = (0, 0, f_z) when the part of (0, 0, f_z) outside range(A)
# is at most RANGE_RTOL * f_z; otherwise its margin is -inf.
RANGE_RTOL = 1e-9
# Clarabel's defaults (1e-8) let t err by ~2e-6 relative where two cables are nearly parallel
# (a long optimal face); the oracle solves tighter.
CLARABEL_TOLERANCES = {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10}
# u_a . w and u_b . w vanish for w = u_a x u_b, but rounding leaves up to sqrt(3) eps each (unit
# u; the rounding of w is at most eps per component). The closed form counts them as this bound
# instead of computing them, so that each ratio stays a valid bound on the optimum even where
# u_a, u_b are parallel up to rounding and w is noise.
CROSS_ROUNDING = 8 * np.finfo(float).eps
# Points per block of the closed form, whose (block,) arrays stay in cache: 4096 was the fastest
# here of 1,024, 4,096 and 24,000 (one block for a whole grid) for 4 to 6 cables.
POINTS_PER_BLOCK = 4096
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
    return _smaller_end(_fast_margins(u, f_min, f_max, forces))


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


def _fast_margins(u: np.ndarray, f_min: float, f_max: float, forces) -> list[TensionResult]:
    """One result per force end: the dual closed form where rank 3, the batched LP elsewhere."""
    n_points, m = u.shape[:2]
    margins, lines = np.empty((len(forces), n_points)), np.empty((len(forces), n_points), int)
    volume = np.empty(n_points)
    for start in range(0, n_points, POINTS_PER_BLOCK):  # blocks small enough to stay in cache
        block = slice(start, start + POINTS_PER_BLOCK)
        margins[:, block], lines[:, block], volume[block], _ = _dual_margins(
            u[block], f_min, f_max, forces)
    closed = volume > VOLUME_TOL  # False where NaN
    if closed.all():  # the usual case: no LP, no masked copies
        return [_result(margin, line, m) for margin, line in zip(margins, lines)]
    rest = np.flatnonzero(~closed & np.isfinite(u).all(axis=(1, 2)))
    results = []
    for margin, line, f_z in zip(margins, lines, forces):
        result = _empty_result(n_points)
        _store(result, closed, margin[closed], line[closed], m)
        for start in range(0, len(rest), LP_CHUNK):
            chunk = rest[start : start + LP_CHUNK]
            _store(result, chunk, *_batched_lp_margin(u[chunk], f_min, f_max, f_z), m)
        results.append(result)
    return results


def _dual_margins(u: np.ndarray, f_min: float, f_max: float, forces, attribute: bool = True):
    """Exact margins of a block of points where A has rank 3: the LP dual, in closed form.

    With f = mid + delta (mid, half: centre and half-width of [f_min, f_max]) the margin is
    half - min ||delta||_inf subject to A delta = r, r = (0, 0, f_z) - mid * sum_i u_i. By LP
    duality (the l1 norm is dual to the l_inf norm) that minimum is the maximum over w != 0 of
    |w . r| / sum_i |u_i . w|, a ratio that is linear-fractional on each cone cut out by the
    planes u_i . w = 0 and so peaks on a vertex of the dual polytope {sum_i |u_i . w| <= 1}: on
    a ray where two planes meet, w = u_a x u_b. So the margin is half minus the largest ratio
    over the m(m-1)/2 cable pairs, for any m >= 3, with no LP where A has rank 3.

    Rounding: each ratio uses one explicit w and counts u_a . w, u_b . w (zero but for
    rounding) as CROSS_ROUNDING, so every ratio is a valid bound (weak duality) even where
    u_a, u_b are parallel up to rounding and w is noise; cables parallel within an angle e move
    the vertices by O(e), so the answer errs by at most ~min(e, eps / e) relative.
    Attribution: at the optimum delta_i = +-||delta||_inf sign(u_i . w) sign(w . r), and the LP
    multiplier of cable i's bound is proportional to |u_i . w|.

    u: (B, m, 3). Returns margins (F, B) [N] and limiting lines (F, B) as in `_store`, one row
    per force end (None unless `attribute`), the volume s1*s2*s3 (B,) = sqrt(sum of the squared
    3x3 minors of A) and the optimal pairs (F, B), indices into `cable_pairs(m)`.
    """
    n_points, m = u.shape[:2]
    half, mid = (f_max - f_min) / 2, (f_max + f_min) / 2
    x, y, z = u.transpose(2, 1, 0)  # (m, B) views; contiguous for `mss.kinematics.cables`
    r_mid = -mid * x.sum(axis=0), -mid * y.sum(axis=0), -mid * z.sum(axis=0)  # r - (0, 0, f_z)
    largest, best = np.zeros((len(forces), n_points)), np.zeros((len(forces), n_points), int)
    volume2, dot, term, l1 = (np.zeros(n_points) for _ in range(4))
    pairs = cable_pairs(m)
    with np.errstate(divide="ignore", invalid="ignore"):  # 0/0 at w = 0, NaN rows: not larger
        for p, (a, b) in enumerate(pairs):
            w = y[a] * z[b] - z[a] * y[b], z[a] * x[b] - x[a] * z[b], x[a] * y[b] - y[a] * x[b]
            l1[:] = CROSS_ROUNDING  # stands for |u_a . w| + |u_b . w|, then sum the others
            for i in set(range(m)) - {a, b}:
                np.multiply(x[i], w[0], out=dot)
                dot += np.multiply(y[i], w[1], out=term)
                dot += np.multiply(z[i], w[2], out=term)
                if i > b:  # each minor det(u_a, u_b, u_i), a < b < i, once
                    volume2 += np.square(dot, out=term)
                l1 += np.abs(dot, out=dot)
            w_r_mid = r_mid[0] * w[0] + r_mid[1] * w[1] + r_mid[2] * w[2]
            for k, f_z in enumerate(forces):
                ratio = np.abs(w_r_mid + f_z * w[2])
                ratio /= l1
                larger = ratio > largest[k]
                np.copyto(largest[k], ratio, where=larger)
                best[k][larger] = p
    if not attribute:
        return half - largest, None, np.sqrt(volume2), best
    first, second = np.array(pairs).T
    lines = np.array([_limiting_line(x, y, z, first[pair], second[pair], r_mid, f_z)
                      for pair, f_z in zip(best, forces)])
    return half - largest, lines, np.sqrt(volume2), best


def cable_pairs(m: int) -> list[tuple[int, int]]:
    """The cable pairs (a, b), a < b, of the closed form, in the order its pair indices use."""
    return list(combinations(range(m), 2))


def closed_form_margins(directions, tension_limits, forces):
    """Margins (F, N) [N] and optimal pairs (F, N) (indices into `cable_pairs(m)`) of the closed
    form for each force f_z in `forces` (F,), and the mask (N,) of points where it holds (A of
    rank 3; elsewhere its values mean nothing). The optimal pair (a, b) names the dual vertex
    w = u_a x u_b, from which `mss.force_certificate` rebuilds an optimal distribution.
    """
    u = np.asarray(directions, dtype=float)
    f_min, f_max = map(float, tension_limits)
    n_points = len(u)
    margins, pairs = np.empty((len(forces), n_points)), np.empty((len(forces), n_points), int)
    volume = np.empty(n_points)
    for start in range(0, n_points, POINTS_PER_BLOCK):
        block = slice(start, start + POINTS_PER_BLOCK)
        margins[:, block], _, volume[block], pairs[:, block] = _dual_margins(u[block], f_min, f_max, forces, attribute=False)
    return margins, pairs, volume > VOLUME_TOL


def _limiting_line(x, y, z, a, b, r_mid, f_z):
    """The limiting line (as in `_store`) of each point from its optimal pair of cables (a, b).

    x, y, z: (m, B) direction components; a, b: (B,) cable indices. Cable i's multiplier is
    proportional to |u_i . w| (w = u_a x u_b); its upper bound binds where u_i . w and w . r
    have the same sign.
    """
    n_points = x.shape[1]
    xa, ya, za, xb, yb, zb = (c[ends, np.arange(n_points)] for ends in (a, b) for c in (x, y, z))
    w = ya * zb - za * yb, za * xb - xa * zb, xa * yb - ya * xb
    cable, signed, largest = np.zeros(n_points, int), np.zeros(n_points), np.full(n_points, -1.0)
    for i in range(len(x)):  # running argmax (argmax over the cable axis is slow)
        dot = x[i] * w[0] + y[i] * w[1] + z[i] * w[2]
        size = np.abs(dot)
        larger = size > largest
        np.copyto(cable, i, where=larger)
        np.copyto(signed, dot, where=larger)
        np.maximum(largest, size, out=largest)
    along = r_mid[0] * w[0] + r_mid[1] * w[1] + (r_mid[2] + f_z) * w[2]  # w . r
    return (signed * along > 0) * len(x) + cable


def _batched_lp_margin(u: np.ndarray, f_min: float, f_max: float, f_z: float):
    """Exact margin for any m and rank: one block-diagonal HiGHS LP maximising the sum of t's.

    The blocks share no variable, so the sum's optimum is every point's own optimum. Each block's
    equalities are A f = b projected on range(A) through an SVD (rows V_r^T f = S_r^-1 U_r^T b,
    r = rank), so every block is feasible and bounded (2t <= f_max - f_min) and one bad point
    cannot make the whole LP infeasible. Points with b outside range(A) get -inf with no solve.
    Used only for the rare rank-deficient or near-singular points (volume <= VOLUME_TOL).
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
