"""Certified cell verdicts for W_f (no tension distribution) and for the cable length limits.

Data form: cells as centres (K, 3) [m] with half sizes (3,) [m] (`mss.certified_cells`); each
classifier returns FREE / FULL / UNSURE / UNSURE_IN / CHILDREN_IN per cell (and no context).

Force. `mss.force_certificate.force_radii` gives each centre a ball proven force-feasible and
one proven force-infeasible: a cell of half diagonal h is FREE when the first radius is >= h,
FULL when the second is; a cell whose centre is infeasible is UNSURE_IN, and CHILDREN_IN when
the infeasible ball also holds its children's centres (h / 2 away), so that the finest children
are kept as witnesses without a look of their own; a child of an infeasible centre (its corner)
cannot be FREE, so its feasible radius is not computed. Witnesses for the over-reach bound come from
`probe_witnesses`: along the margin's gradient, at multiples of its linear estimate of the
distance to W_f.

Cable lengths are 1-Lipschitz in D: FREE when every length at the centre lies in
[low + h, high - h], FULL when one lies below low - h or above high + h.
"""

import numpy as np

from .certified_cells import CHILDREN_IN, FREE, FULL, UNSURE, UNSURE_IN
from .conditions import MARGIN_TOLERANCE
from .force_certificate import ForceRadii, force_radii
from .kinematics import ON_PULLEY_TOLERANCE, cables
from .tension import tension_margin

PROBE_FACTORS = (1.0, 1.05, 1.2, 1.5, 2.0, 3.0)  # multiples of the linear estimate of the distance to W_f
PROBE_STEP = 1e-6  # [m] added to every probe distance, so a probe at margin 0 steps over the boundary


def force_infeasible(mss, points) -> np.ndarray:
    """(N,) bool: no tension distribution within the limits at `points` (the grid's own test)."""
    _, u = cables(mss.pulley_positions, points)
    return ~(tension_margin(u, mss.tension_limits, mss.suspension_force_range).margin >= -MARGIN_TOLERANCE)


def probe_witnesses(mss, points) -> np.ndarray:
    """(N, 3) [m] a force-infeasible position near each point (NaN where none was found).

    The margin m and its first-order gradient g give the linear estimate m / |g| of the distance
    to W_f along -g; points at a few multiples of it are tested (by the grid's own test), and the
    nearest infeasible one is the witness. Points that are infeasible themselves are their own.
    """
    points = np.asarray(points, float)
    radii = force_radii(mss, points)
    witness = np.full_like(points, np.nan)
    inside = radii.margin < -MARGIN_TOLERANCE
    witness[inside] = points[inside]
    norm = np.linalg.norm(radii.gradient, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        direction = -radii.gradient / norm[:, None]
        estimate = radii.margin / norm
    pending = np.flatnonzero(~inside & np.isfinite(estimate) & np.isfinite(direction).all(axis=1))
    for factor in PROBE_FACTORS:
        if len(pending) == 0:
            break
        probes = points[pending] + (factor * estimate[pending] + PROBE_STEP)[:, None] * direction[pending]
        hit = force_infeasible(mss, probes)
        witness[pending[hit]] = probes[hit]
        pending = pending[~hit]
    return witness


def length_witnesses(mss, points) -> np.ndarray:
    """(N, 3) [m] the nearest position outside the cable length limits to each point (its own if
    it is outside; NaN without limits): along the cable whose length is nearest a limit."""
    points = np.asarray(points, float)
    if mss.cable_length_limits is None:
        return np.full_like(points, np.nan)
    low, high = mss.cable_length_limits
    pulleys = mss.pulley_positions
    offsets = points[:, None, :] - pulleys[None]  # (N, m, 3)
    lengths = np.linalg.norm(offsets, axis=2)
    target = np.where(high - lengths < lengths - low, high * (1 + 1e-9) + 1e-9, max(low * (1 - 1e-9) - 1e-9, 0.0))
    outside = (lengths < low) | (lengths > high)
    target = np.where(outside, lengths, target)
    cable = np.abs(target - lengths).argmin(axis=1)
    rows = np.arange(len(points))
    with np.errstate(invalid="ignore", divide="ignore"):
        scale = target[rows, cable] / lengths[rows, cable]
    return pulleys[cable] + scale[:, None] * offsets[rows, cable]


class ForceCells:
    """W_f classifier of a scene's MSS: `classify(centres, half, context)`. Cells of half
    diagonal `finest_reach` [m] or less are kept whether FULL or UNSURE_IN, so their infeasible
    radius is not computed. The context (K, 1) says whether the parent's centre (a corner of
    each of its children) is force-infeasible: such a child cannot be FREE, so its feasible
    radius is not computed either (None: not known, as for the root cells)."""

    def __init__(self, mss, finest_reach: float = 0.0):
        self.mss = mss
        self.finest_reach = finest_reach

    def classify(self, centres: np.ndarray, half: np.ndarray, context):
        reach = float(np.linalg.norm(half))
        infeasible = reach > self.finest_reach * (1 + 1e-9)
        corner_in = np.zeros(len(centres), dtype=bool) if context is None else context[:, 0]
        radii = _radii(self.mss, centres, corner_in, infeasible)
        centre_in = radii.margin < -MARGIN_TOLERANCE
        status = np.where(radii.feasible_radius >= reach, FREE, np.where(radii.infeasible_radius >= reach, FULL, UNSURE))
        status[(status == UNSURE) & centre_in] = UNSURE_IN
        status[(status == UNSURE_IN) & (radii.infeasible_radius >= reach / 2)] = CHILDREN_IN
        return status.astype(np.int8), centre_in[:, None]


def _radii(mss, centres: np.ndarray, corner_in: np.ndarray, infeasible: bool) -> ForceRadii:
    """`force_radii` at the centres, without the feasible radius where `corner_in` (N,)."""
    if not corner_in.any():
        return force_radii(mss, centres, infeasible)
    radii = ForceRadii(np.empty(len(centres)), np.empty(len(centres)), np.empty(len(centres)), np.empty((len(centres), 3)))
    for rows, feasible in ((np.flatnonzero(corner_in), False), (np.flatnonzero(~corner_in), True)):
        for whole, part in zip(radii, force_radii(mss, centres[rows], infeasible, feasible)):
            whole[rows] = part
    return radii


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
        children_in = ((lengths < low - reach / 2) | (lengths > high + reach / 2)).any(axis=1)
        status = np.where(free, FREE, np.where(full, FULL, np.where(children_in, CHILDREN_IN, np.where(centre_in, UNSURE_IN, UNSURE))))
        return status.astype(np.int8), context
