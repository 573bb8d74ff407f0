"""The collision fast path for primitives (convex solids with a closed-form signed distance).

Analytic in float64, from what the shape gives (`mss.shapes.Primitive`):
- A segment D -> F (F the pulley or E) missing the bounding box grown by r + PAD is free; one
  whose axis passes through the inscribed box shrunk by PAD collides. The signed distance is
  convex, so along the segment it is a convex function of s in [0, 1]: with a closed form for
  the segment's distance (a box) that decides the rest; otherwise a vectorised golden-section
  search brackets the minimum; with Lipschitz constant |F - D| it gives a certified lower bound
  (free if above r + PAD) and, evaluated on the inner stretch [r, l - r] from D, an upper bound
  (collides if below r - PAD). The flat-ended cylinder of radius r contains the capsule of the
  inner stretch and lies in the capsule of the whole segment, so both verdicts hold for the
  exact part. With a closed form for the closest point along a segment (a sphere) the minimum
  is evaluated there directly.
- Platform: signed distance of D against r_platform +- PAD.
- Undecided (within PAD of the boundary, or where only the flat cylinder ends are near the
  obstacle) -> FCL.
"""

import math

import numpy as np

from ..geometry import norm_columns, segment_box_interval
from .checker import PAD, ObstacleChecker
from .parts import MIN_SEGMENT_LENGTH

GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0
GOLDEN_MAX_ITERATIONS = 60
GOLDEN_CHECK_EVERY = 4


class PrimitiveChecker(ObstacleChecker):
    def __init__(self, obstacle, mss):
        super().__init__(obstacle, mss)
        inscribed = self.shape.inscribed_half
        self.core = None if inscribed is None else inscribed - PAD
        self.signed_distance = self.shape.signed_distance

    def platform_verdicts(self, start, radius):
        distance = self.signed_distance(start)
        hit, miss = distance < radius - PAD, distance > radius + PAD
        return hit, ~hit & ~miss

    def segment_verdicts(self, part_of, start, axis, radius):
        hit, miss = self._segment_verdicts(start, axis, norm_columns(axis), radius)
        return hit, ~hit & ~miss

    def _segment_verdicts(self, start, axis, length, radius):
        """(hit, miss) certain verdicts for flat cylinders of `radius` (K,) from start along axis."""
        n = start.shape[1]
        inner = length > 2 * radius
        safe = np.where(length > 0, length, 1.0)
        inner_lo = np.where(inner, radius / safe, 1.0)
        inner_hi = np.where(inner, 1.0 - radius / safe, 0.0)
        if self.shape.closest_parameter is not None:  # closed form: the closest point along the segment
            along = self.shape.closest_parameter(start, axis, length)
            closest = self.signed_distance(start + along * axis)
            s_in = np.clip(along, inner_lo, inner_hi)
            inner_distance = self.signed_distance(start + s_in * axis)
            return inner & (inner_distance < radius - PAD), closest > radius + PAD
        hit = np.zeros(n, dtype=bool)
        miss = np.zeros(n, dtype=bool)
        s0, s1 = segment_box_interval(start, axis, self.half[:, None] + (radius + PAD)[None, :])
        near = s0 <= s1
        miss[~near] = True
        if self.core is not None:
            c0, c1 = segment_box_interval(start, axis, np.maximum(self.core, 0.0))
            hit[near & (c0 <= c1) & (length > MIN_SEGMENT_LENGTH)] = True  # the axis runs through the solid
        rows = np.flatnonzero(near & ~hit)
        if len(rows) == 0:
            return hit, miss
        take = lambda array: np.take(array, rows, axis=-1)  # noqa: E731
        if self.shape.segment_distance is not None:  # closed form: the distance to the solid
            start, axis, radius = take(start), take(axis), take(radius)
            whole = self.shape.segment_distance(start, axis)
            inner_start = start + take(inner_lo) * axis
            inner_part = self.shape.segment_distance(inner_start, (take(inner_hi) - take(inner_lo)) * axis)
            miss[rows] = whole > radius + PAD
            hit[rows] = take(inner) & (inner_part < radius - PAD)
        else:
            sub_hit, sub_miss = _golden_verdicts(
                self.signed_distance, take(start), take(axis), take(length), take(s0), take(s1),
                take(radius), take(inner_lo), take(inner_hi), take(inner),
            )
            hit[rows] = sub_hit
            miss[rows] = sub_miss
        return hit, miss


def _golden_verdicts(signed_distance, start, axis, length, s0, s1, radius, inner_lo, inner_hi, inner):
    """Certified (hit, miss) for min over s of signed_distance(start + s axis) against radius (K,).

    The function is convex in s, so golden-section keeps its minimiser inside [lo, hi]. With
    Lipschitz constant `length`, best - length (hi - lo) is a lower bound of the minimum over
    [s0, s1] (the only stretch inside the grown bounding box, which holds every point within
    radius + PAD); its value at the best s clipped to the inner stretch is an upper bound there.
    """
    n = start.shape[1]
    hit = np.zeros(n, dtype=bool)
    miss = np.zeros(n, dtype=bool)
    active = np.arange(n)

    def value(s):
        return signed_distance(start + s * axis)

    lo, hi = s0.copy(), s1.copy()
    x1, x2 = hi - GOLDEN * (hi - lo), lo + GOLDEN * (hi - lo)
    f1, f2 = value(x1), value(x2)
    for iteration in range(1, GOLDEN_MAX_ITERATIONS + 1):
        left = f1 <= f2  # the minimiser lies in [lo, x2]
        hi = np.where(left, x2, hi)
        lo = np.where(left, lo, x1)
        x_new = np.where(left, hi - GOLDEN * (hi - lo), lo + GOLDEN * (hi - lo))
        f_new = value(x_new)
        x1, x2 = np.where(left, x_new, x2), np.where(left, x1, x_new)
        f1, f2 = np.where(left, f_new, f2), np.where(left, f1, f_new)
        if iteration % GOLDEN_CHECK_EVERY and iteration != GOLDEN_MAX_ITERATIONS:
            continue
        best_s = np.where(f1 <= f2, x1, x2)
        best_f = np.minimum(f1, f2)
        is_miss = best_f - length * (hi - lo) > radius + PAD
        is_hit = inner & ~is_miss & (value(np.clip(best_s, inner_lo, inner_hi)) < radius - PAD)
        miss[active[is_miss]] = True
        hit[active[is_hit]] = True
        keep = np.flatnonzero(~(is_miss | is_hit))
        if len(keep) == 0:
            break
        if len(keep) < len(active):
            active, lo, hi, x1, x2, f1, f2, length, inner_lo, inner_hi, inner, radius = (
                np.take(array, keep) for array in (active, lo, hi, x1, x2, f1, f2, length, inner_lo, inner_hi, inner, radius)
            )
            start, axis = np.take(start, keep, axis=1), np.take(axis, keep, axis=1)
    return hit, miss
