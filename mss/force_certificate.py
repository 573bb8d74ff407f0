"""Certified radii of force feasibility: how far D may move with its verdict proven unchanged.

Data form: points (N, 3) [m] in the lab frame; `force_radii` returns a `ForceRadii` of (N,)
arrays: the tension margin [N] over the f_z range, the radius [m] of a ball around each point in
which every D is force-feasible, the radius of one in which every D is force-infeasible, and the
margin's gradient [N/m] (first order, for probes). `mss.safe_force` uses them on cells (a cell of
half diagonal h is proven feasible when its centre's feasible radius is >= h), `mss.path_check`
along a move. Any number m >= 3 of cables; all arithmetic is over (m, N) component arrays.

The proofs, at a centre C with cable lengths l_i, unit directions u_i and P_i = I - u_i u_i^T, for
a move Delta with |Delta| <= h <= l_min / 2: |u_i' - u_i| <= 2 h / l_i and
u_i' - u_i = -P_i Delta / l_i + R_i with |R_i| <= 4 h^2 / l_i^2 (tested in tests/mss).

Feasible radius. The closed form (`mss.tension.closed_form_margins`) names the optimal dual
vertex w = u_a x u_b; the optimal distribution has every other cable i (the tight set T) at
delta_i = s_i phi from the middle of the limits (phi = half - margin, s_i = sign(u_i . w)
sign(w . r)) and cables a, b solved from the rest: f* (checked: its residual e = |A f* - F| is
counted). At C + Delta the correction g = G Delta + g2 keeps A' f = F: G Delta makes
A G Delta = K Delta with K = sum_i f*_i P_i / l_i, chosen so that every tight cable moves by the
same amount (the LP's own first-order response: G's rows are M^-1 K for M = [u_a, u_b, sum_T s_i
u_i], signed s_i on T), and g2 = A'^+ (rest) with |rest| <= e + h^2 (4 sum_i f*_i / l_i^2 +
2 sum_i |G_i| / l_i) and sigma(A') >= sigma(A) - 2 h sqrt(sum_i 1 / l_i^2). Cable i keeps its
limits while slack_i - h |G_i| - |rest| / sigma(A') >= 0, a quadratic in h whose smallest positive
root is cable i's radius; the point's radius is the smallest over cables and over the two f_z
ends (the margin is concave in f_z).

Infeasible radius (margin < -MARGIN_TOLERANCE). Weak duality: for any unit w the margin at D' is
at most half - |w . r'| / sum_i |u_i' . w| (r' = F - mid sum_i u_i'). Keeping C's optimal w,
|w . r'| >= |w . r| - h mid |sum_i P_i w / l_i| - 4 h^2 mid S_2 and
sum_i |u_i' . w| <= sum_i |u_i . w| + h sum_i |P_i w| / l_i + 4 h^2 S_2 (S_2 = sum_i 1 / l_i^2),
so D' is infeasible while a quadratic in h stays positive; the radius of either f_z end serves.

Points where the closed form does not hold (A of rank < 3, or D on a pulley) get radius 0.
"""

from typing import NamedTuple

import numpy as np

from .conditions import MARGIN_TOLERANCE
from .kinematics import cables
from .tension import POINTS_PER_BLOCK, cable_pairs, closed_form_margins, tension_margin

EIGENVALUE_ROUNDING = 1e-12  # relative to the trace: subtracted, so sigma(A) is never overestimated


class ForceRadii(NamedTuple):
    margin: np.ndarray  # (N,) [N] tension margin over the f_z range (the smaller end's)
    feasible_radius: np.ndarray  # (N,) [m] every D within it is force-feasible (0: not proven)
    infeasible_radius: np.ndarray  # (N,) [m] every D within it is force-infeasible (0: not proven)
    gradient: np.ndarray  # (N, 3) [N/m] first-order gradient of the margin at the smaller end


def smallest_eigenvalue(xx, yy, zz, xy, xz, yz):
    """(N,) smallest eigenvalue of symmetric 3 x 3 matrices given by components (N,) (trigonometric)."""
    q = (xx + yy + zz) / 3
    p1 = xy * xy + xz * xz + yz * yz
    a, b, c = xx - q, yy - q, zz - q
    p = np.sqrt((a * a + b * b + c * c + 2 * p1) / 6)
    with np.errstate(invalid="ignore", divide="ignore"):
        det = a * (b * c - yz * yz) - xy * (xy * c - yz * xz) + xz * (xy * yz - b * xz)
        half_det = np.clip(np.nan_to_num(det / (p * p * p)) / 2, -1.0, 1.0)
    return q + 2 * p * np.cos(np.arccos(half_det) / 3 + 2 * np.pi / 3)


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross(a, b):
    return np.stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _smallest_root(c0, c1, c2):
    """Smallest positive root of c0 - c1 h + c2 h^2 (c0 > 0, c1 >= 0); 0 where c0 <= 0."""
    with np.errstate(invalid="ignore", divide="ignore"):
        root = 2 * c0 / (c1 + np.sqrt(np.maximum(c1 * c1 - 4 * c0 * c2, 0.0)))
    return np.where(c0 > 0, np.nan_to_num(root, nan=0.0, posinf=0.0), 0.0)


def _dual_vertex(u, mid, f_z, pair):
    """Unit w = u_a x u_b of the optimal pair, r = F - mid sum_i u_i (3, N), u_i . w (m, N), a, b."""
    m, n = u.shape[1:]
    first, second = np.array(cable_pairs(m)).T
    a, b = first[pair], second[pair]
    columns = np.arange(n)
    w = _cross(u[:, a, columns], u[:, b, columns])
    w /= np.sqrt(_dot(w, w))
    r = -mid * u.sum(axis=1)
    r[2] += f_z
    along = (u * w[:, None, :]).sum(axis=0)
    return w, r, along, a, b


def _feasible_radius(u, lengths, f_min, f_max, f_z, margin, pair):
    """(N,) feasible radius [m] and (3, N) margin gradient [N/m] at one f_z end (module docstring).

    u: (3, m, N) directions, lengths (m, N), margin (N,) >= 0 from the closed form, pair (N,).
    """
    m, n = lengths.shape
    columns = np.arange(n)
    half, mid = (f_max - f_min) / 2, (f_max + f_min) / 2
    w, r, along, a, b = _dual_vertex(u, mid, f_z, pair)
    u_a, u_b = u[:, a, columns], u[:, b, columns]
    sign = np.sign(along) * np.sign(_dot(w, r))
    sign[a, columns] = sign[b, columns] = 0.0  # the tight set T: every cable but a and b
    delta = sign * (half - margin)
    rest = r - (u * delta).sum(axis=1)
    cos_ab = _dot(u_a, u_b)
    det = 1 - cos_ab * cos_ab
    qa, qb = _dot(u_a, rest), _dot(u_b, rest)
    delta[a, columns] = (qa - cos_ab * qb) / det
    delta[b, columns] = (qb - cos_ab * qa) / det
    tensions = mid + delta
    residual = -(u * tensions).sum(axis=1)
    residual[2] += f_z
    error = np.sqrt(_dot(residual, residual))
    slack = half - np.abs(delta)

    inverse = 1.0 / lengths
    weight = tensions * inverse  # f*_i / l_i
    k_diag = weight.sum(axis=0)
    stiffness = {(p, q): (k_diag if p == q else 0.0) - (weight * u[p] * u[q]).sum(axis=0) for p in range(3) for q in range(p, 3)}

    def apply(vector):  # K vector (K symmetric)
        return np.stack([sum(stiffness[min(p, q), max(p, q)] * vector[q] for q in range(3)) for p in range(3)])

    v = (u * sign).sum(axis=1)
    normal = _cross(u_a, u_b)  # M^-1 has rows (u_b x v, v x u_a, u_a x u_b) / det M, det M = v . (u_a x u_b)
    det_m = _dot(normal, v)
    row_psi = apply(normal) / det_m
    row_a = apply(_cross(u_b, v)) / det_m
    row_b = apply(_cross(v, u_a)) / det_m
    size = np.broadcast_to(np.sqrt(_dot(row_psi, row_psi)), (m, n)).copy()
    size[a, columns] = np.sqrt(_dot(row_a, row_a))
    size[b, columns] = np.sqrt(_dot(row_b, row_b))

    gram = {(p, q): (u[p] * u[q]).sum(axis=0) for p in range(3) for q in range(p, 3)}
    trace = gram[0, 0] + gram[1, 1] + gram[2, 2]
    smallest = smallest_eigenvalue(gram[0, 0], gram[1, 1], gram[2, 2], gram[0, 1], gram[0, 2], gram[1, 2])
    sigma = np.sqrt(np.maximum(smallest - EIGENVALUE_ROUNDING * trace, 0.0))
    beta = 2 * np.sqrt((inverse * inverse).sum(axis=0))
    second_order = 4 * (weight * inverse).sum(axis=0) + 2 * (size * inverse).sum(axis=0)
    c0 = slack * sigma - error
    c1 = slack * beta + size * sigma
    c2 = size * beta - second_order
    return _smallest_root(c0, c1, c2).min(axis=0), -row_psi


def _infeasible_radius(u, lengths, f_min, f_max, f_z, pair):
    """(N,) infeasible radius [m] at one f_z end (module docstring); u, lengths as above."""
    half, mid = (f_max - f_min) / 2, (f_max + f_min) / 2
    w, r, along, _, _ = _dual_vertex(u, mid, f_z, pair)
    inverse = 1.0 / lengths
    ceiling = half + MARGIN_TOLERANCE
    pull = (w[:, None, :] - along[None] * u) * inverse  # P_i w / l_i, (3, m, N)
    pull = pull.sum(axis=1)
    c0 = np.abs(_dot(w, r)) - ceiling * np.abs(along).sum(axis=0)
    c1 = mid * np.sqrt(_dot(pull, pull)) + ceiling * (np.sqrt(np.maximum(1 - along * along, 0.0)) * inverse).sum(axis=0)
    c2 = -4 * (inverse * inverse).sum(axis=0) * (mid + ceiling)
    return _smallest_root(c0, c1, c2) * (1 - 1e-9)


def force_radii(mss, points, infeasible: bool = True, feasible: bool = True) -> ForceRadii:
    """Margins and certified radii (`ForceRadii`) at D positions `points` (N, 3) [m] of `mss`;
    without `infeasible` the infeasible radius is left 0 (not computed), without `feasible` the
    feasible radius and the gradient (the costly part where the margin is >= 0)."""
    points = np.atleast_2d(np.asarray(points, float))
    n = len(points)
    result = ForceRadii(np.empty(n), np.empty(n), np.empty(n), np.empty((n, 3)))
    for start in range(0, n, POINTS_PER_BLOCK):  # blocks whose (m, block) arrays stay in cache
        block = slice(start, start + POINTS_PER_BLOCK)
        for whole, part in zip(result, _block_radii(mss, points[block], infeasible, feasible)):
            whole[block] = part
    return result


def _block_radii(mss, points, with_infeasible: bool, with_feasible: bool = True) -> ForceRadii:
    lengths, directions = cables(mss.pulley_positions, points)
    f_min, f_max = map(float, mss.tension_limits)
    forces = sorted(set(mss.suspension_force_range))
    margins, pairs, closed = closed_form_margins(directions, mss.tension_limits, forces)
    n = len(points)
    reach = lengths.min(axis=1) / 2
    closed &= reach > 0
    margin = np.where(closed, margins.min(axis=0), np.nan)
    feasible = np.where(margin >= 0, reach, 0.0) if with_feasible else np.zeros(n)
    infeasible, gradient = np.zeros(n), np.zeros((3, n))
    worse = margins.argmin(axis=0)
    u, l_t = np.ascontiguousarray(directions.transpose(2, 1, 0)), np.ascontiguousarray(lengths.T)  # (3, m, N): sums over m stay fast
    for k, (end, pair, f_z) in enumerate(zip(margins, pairs, forces)):
        rows = np.flatnonzero((margin >= 0) & with_feasible)
        radius, grad = _feasible_radius(u[:, :, rows], l_t[:, rows], f_min, f_max, f_z, end[rows], pair[rows])
        feasible[rows] = np.minimum(feasible[rows], radius)
        gradient[:, rows] = np.where(worse[rows] == k, grad, gradient[:, rows])
        rows = np.flatnonzero(closed & (end < -MARGIN_TOLERANCE) if with_infeasible else np.zeros(n, dtype=bool))
        radius = _infeasible_radius(u[:, :, rows], l_t[:, rows], f_min, f_max, f_z, pair[rows])
        infeasible[rows] = np.maximum(infeasible[rows], np.minimum(radius, reach[rows]))
    if not closed.all():  # rank-deficient points: the exact margin from the LP path, no radius
        rest = np.flatnonzero(~closed)
        margin[rest] = tension_margin(directions[rest], mss.tension_limits, mss.suspension_force_range).margin
    return ForceRadii(margin, feasible, infeasible, gradient.T)
