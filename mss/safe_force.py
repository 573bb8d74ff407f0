"""Certified cell verdicts for W_f (no tension distribution) and for the cable length limits.

Data form: cells as centres (K, 3) [m] with half sizes (3,) [m] (`mss.certified_cells`); each
classifier returns FREE / FULL / UNSURE / UNSURE_IN per cell (and no context).

Force. At the centre C: m the tension margin (the smaller of the two ends of an f_z range), A the
structure matrix with smallest singular value sigma, l_i the cable lengths, P_i = I - u_i u_i^T,
and h the cell's half diagonal (every D' of the cell has |D' - C| <= h, h <= l_min / 2). For a
unit direction, u_i' - u_i = -P_i (D' - C) / l_i + R_i with |R_i| <= 4 h^2 / l_i^2 (exact
algebra, valid for h <= l_i), and |u_i' - u_i| <= 2 h / l_i.

- FREE (every D' feasible): a distribution f* at C with margin m, so m + f_min <= f*_i <= f_max - m,
  corrected by -A'^+ (A' - A) f* (which keeps A' f = (0, 0, f_z)), keeps a margin of at least
  m - |(A' - A) f*| / sigma(A'), with |(A' - A) f*| <= (f_max - m) (lambda_max(G) h + 4 h^2 S_2)
  (G = sum_i P_i / l_i, S_2 = sum_i 1 / l_i^2, P_i positive semidefinite and f*_i <= f_max - m)
  and sigma(A') >= sigma - h beta, beta = 2 sqrt(S_2). FREE when that stays >= 0. This is the
  first-order form of the certificate `mss.path_check.certified_radius` uses (the same
  perturbation, with f_max |u_i' - u_i| summed): about 2 to 3 times less conservative.
- FULL (every D' infeasible): if a distribution f' in [f_min, f_max] existed at D', correcting it
  to C by -A^+ (A - A') f' would give C a margin >= -f_max (h S_1' + 4 h^2 S_2') / sigma, with
  S_k' = sum_i 1 / (l_i - h)^k bounding the same sums at D'; FULL when that is above m (m < 0).
  Both ends of an f_z range are covered: the margin m is the worse end's.
- Otherwise UNSURE, or UNSURE_IN when the centre itself is infeasible (a witness for the
  over-reach bound).

Cable lengths are 1-Lipschitz in D: FREE when every length at the centre lies in
[low + h, high - h], FULL when one lies below low - h or above high + h.
"""

import numpy as np

from .certified_cells import FREE, FULL, UNSURE, UNSURE_IN
from .conditions import MARGIN_TOLERANCE
from .kinematics import ON_PULLEY_TOLERANCE, cables
from .tension import tension_margin


def symmetric_eigenvalues(matrices: np.ndarray) -> np.ndarray:
    """(N, 3) ascending eigenvalues of symmetric 3 x 3 matrices (N, 3, 3), closed form (trigonometric)."""
    a = matrices
    q = np.trace(a, axis1=1, axis2=2) / 3
    p1 = a[:, 0, 1] ** 2 + a[:, 0, 2] ** 2 + a[:, 1, 2] ** 2
    p2 = (a[:, 0, 0] - q) ** 2 + (a[:, 1, 1] - q) ** 2 + (a[:, 2, 2] - q) ** 2 + 2 * p1
    p = np.sqrt(p2 / 6)
    with np.errstate(invalid="ignore", divide="ignore"):
        b = (a - q[:, None, None] * np.eye(3)) / p[:, None, None]
    r = np.clip(np.nan_to_num(np.linalg.det(b)) / 2, -1.0, 1.0)
    phi = np.arccos(r) / 3
    largest = q + 2 * p * np.cos(phi)
    smallest = q + 2 * p * np.cos(phi + 2 * np.pi / 3)
    return np.stack([smallest, 3 * q - largest - smallest, largest], axis=1)


def _structure(u: np.ndarray, f_z: float):
    """Least-norm tensions f_p (N, m) of A f = (0, 0, f_z), A^+ (N, m, 3), null vector (N, m) (zero
    unless m = 4) and sigma_min (N,) for unit directions u (N, m, 3)."""
    gram = np.einsum("nia,nib->nab", u, u)
    with np.errstate(invalid="ignore", divide="ignore"):
        inverse = np.linalg.inv(np.where(np.isfinite(gram).all(axis=(1, 2))[:, None, None] & (np.abs(np.linalg.det(gram)) > 1e-12)[:, None, None], gram, np.eye(3)))
    pseudo = np.einsum("nia,nab->nib", u, inverse)
    f_p = f_z * pseudo[:, :, 2]
    null = np.zeros(u.shape[:2])
    if u.shape[1] == 4:
        for i in range(4):
            rest = [k for k in range(4) if k != i]
            null[:, i] = (-1) ** i * np.linalg.det(u[:, rest, :])
    sigma = np.sqrt(np.maximum(symmetric_eigenvalues(gram)[:, 0], 0.0))
    return f_p, pseudo, null, sigma


def _best_distribution(f_p, null, f_min: float, f_max: float, margin):
    """A tension vector f_p + lambda n with (about) the largest margin: the middle of the lambda
    interval where every cable keeps the computed `margin` (N,). Returns (N, m)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        low = (f_min + margin[:, None] - f_p) / null
        high = (f_max - margin[:, None] - f_p) / null
    rising = null > 0
    lower = np.where(null == 0, -np.inf, np.where(rising, low, high)).max(axis=1)
    upper = np.where(null == 0, np.inf, np.where(rising, high, low)).min(axis=1)
    lam = np.where(np.isfinite(lower) & np.isfinite(upper), (lower + upper) / 2, 0.0)
    return f_p + lam[:, None] * null


def free_verdicts(u, lengths, f_min: float, f_max: float, f_z: float, margin, h: float) -> np.ndarray:
    """(N,) bool: every D within h of the centres is force-feasible at f_z (module docstring)."""
    f_p, pseudo, null, sigma = _structure(u, f_z)
    inverse = 1.0 / lengths
    s2 = (inverse**2).sum(axis=1)
    conditioned = sigma - h * 2.0 * np.sqrt(s2)
    if u.shape[1] > 4:  # no closed-form distribution: bound f* by f_max - margin (zeroth order in the null space)
        projectors = inverse.sum(axis=1)[:, None, None] * np.eye(3) - np.einsum("ni,nia,nib->nab", inverse, u, u)
        with np.errstate(invalid="ignore", divide="ignore"):
            loss = (f_max - margin) * (symmetric_eigenvalues(projectors)[:, 2] * h + 4 * h * h * s2) / conditioned
        return (conditioned > 0) & (margin - loss >= 0)
    tensions = _best_distribution(f_p, null, f_min, f_max, margin) if u.shape[1] == 4 else f_p
    slack = np.minimum(tensions - f_min, f_max - tensions)  # (N, m)
    stiffness = np.einsum("ni,ab->nab", tensions * inverse, np.eye(3)) - np.einsum("ni,nia,nib->nab", tensions * inverse, u, u)
    rows = np.einsum("nib,nbc->nic", pseudo, stiffness)  # A^+ K, (N, m, 3)
    weight = 1.0 / np.maximum(slack, 1e-6) ** 2
    with np.errstate(invalid="ignore", divide="ignore"):
        z = -np.einsum("ni,ni,nic->nc", weight, null, rows) / (weight * null**2).sum(axis=1)[:, None]
    rows = rows + null[:, :, None] * np.nan_to_num(z, nan=0.0, posinf=0.0, neginf=0.0)[:, None, :]
    residual = 4 * h * h * (tensions * inverse**2).sum(axis=1) + h * h * 2.0 * np.sqrt(s2) * np.linalg.norm(rows, axis=(1, 2))
    with np.errstate(invalid="ignore", divide="ignore"):
        worst = (slack - h * np.linalg.norm(rows, axis=2)).min(axis=1) - residual / conditioned
    return (conditioned > 0) & (worst >= 0)


def force_cell_verdicts(mss, centres: np.ndarray, reach: float) -> np.ndarray:
    """(N,) FREE / FULL / UNSURE / UNSURE_IN of cells of half diagonal `reach` [m] at `centres`."""
    all_lengths, all_u = cables(mss.pulley_positions, centres)
    f_min, f_max = mss.tension_limits
    h = reach
    status = np.full(len(centres), UNSURE, dtype=np.int8)  # a cell reaching within 2 h of a pulley
    rows = np.flatnonzero((all_lengths.min(axis=1) >= 2 * h) & np.isfinite(all_u).all(axis=(1, 2)))
    u, lengths = all_u[rows], all_lengths[rows]
    free = np.ones(len(rows), dtype=bool)
    margin = np.full(len(rows), np.inf)
    for f_z in sorted(set(mss.suspension_force_range)):
        end = tension_margin(u, mss.tension_limits, (f_z, f_z)).margin
        margin = np.minimum(margin, end)
        finite = np.isfinite(end)
        free &= finite & free_verdicts(u, lengths, f_min, f_max, f_z, np.where(finite, end, 0.0), h)
    sigma = _structure(u, 1.0)[3]
    shrunk = 1.0 / (lengths - h)
    with np.errstate(invalid="ignore", divide="ignore"):
        gain = f_max * (h * shrunk.sum(axis=1) + 4.0 * h * h * (shrunk**2).sum(axis=1)) / sigma
    full = np.isfinite(margin) & (sigma > 0) & (margin < -MARGIN_TOLERANCE) & (margin + gain < 0)
    centre_in = ~(margin >= -MARGIN_TOLERANCE)
    status[rows] = np.where(free, FREE, np.where(full, FULL, np.where(centre_in, UNSURE_IN, UNSURE)))
    return status


PROBE_STEP = 1e-5  # [m] finite-difference step of the margin gradient for witness probes
PROBE_FACTORS = (1.02, 1.2, 1.5, 2.0, 3.0, 5.0)  # multiples of the linear estimate of the distance to W_f


def force_infeasible(mss, points) -> np.ndarray:
    """(N,) bool: no tension distribution within the limits at `points` (the grid's own test)."""
    _, u = cables(mss.pulley_positions, points)
    return ~(tension_margin(u, mss.tension_limits, mss.suspension_force_range).margin >= -MARGIN_TOLERANCE)


def probe_distances(mss, points) -> np.ndarray:
    """(N,) [m] distance from each point to a force-infeasible point found near it (inf if none).

    The margin m and its gradient g (finite differences) give the linear estimate m / |g| of the
    distance to W_f along -g; points at a few multiples of it are tested, and the nearest that is
    infeasible (by the same test as the grid) is the witness.
    """
    points = np.asarray(points, float)
    _, u = cables(mss.pulley_positions, points)
    margin = tension_margin(u, mss.tension_limits, mss.suspension_force_range).margin
    gradient = np.empty_like(points)
    for axis in range(3):
        step = np.zeros(3)
        step[axis] = PROBE_STEP
        _, shifted = cables(mss.pulley_positions, points + step)
        gradient[:, axis] = (tension_margin(shifted, mss.tension_limits, mss.suspension_force_range).margin - margin) / PROBE_STEP
    norm = np.linalg.norm(gradient, axis=1)
    distance = np.full(len(points), np.inf)
    with np.errstate(invalid="ignore", divide="ignore"):
        direction = -gradient / norm[:, None]
        estimate = np.maximum(margin, 0.0) / norm
    usable = np.isfinite(estimate) & np.isfinite(direction).all(axis=1)
    for factor in PROBE_FACTORS:
        rows = np.flatnonzero(usable & ~np.isfinite(distance))
        if len(rows) == 0:
            break
        reach = factor * estimate[rows] + PROBE_STEP
        hit = force_infeasible(mss, points[rows] + reach[:, None] * direction[rows])
        distance[rows[hit]] = reach[hit]
    return distance


class ForceCells:
    """W_f classifier of a scene's MSS: `classify(centres, half, context)`."""

    def __init__(self, mss):
        self.mss = mss

    def classify(self, centres: np.ndarray, half: np.ndarray, context):
        return force_cell_verdicts(self.mss, centres, float(np.linalg.norm(half))), context


class LengthCells:
    """Cable-length-limit classifier (the third cause in the infeasible map)."""

    def __init__(self, mss):
        self.mss = mss

    def classify(self, centres: np.ndarray, half: np.ndarray, context):
        reach = float(np.linalg.norm(half))
        lengths = np.linalg.norm(self.mss.pulley_positions[None] - centres[:, None], axis=2)
        low, high = self.mss.cable_length_limits or (0.0, np.inf)
        low = max(low, ON_PULLEY_TOLERANCE)
        free = ((lengths >= low + reach) & (lengths <= high - reach)).all(axis=1)
        full = ((lengths < low - reach) | (lengths > high + reach)).any(axis=1)
        centre_in = ((lengths < low) | (lengths > high)).any(axis=1)
        status = np.where(free, FREE, np.where(full, FULL, np.where(centre_in, UNSURE_IN, UNSURE))).astype(np.int8)
        return status, context
