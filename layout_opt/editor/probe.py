"""The point probe: is D feasible at one position, and if not, why, in words.

The verdict and its causes are those of `mss.check_points` (fast path): the lowest MSS part that
touches an obstacle and that obstacle (and every other obstacle touched), the cable whose
tension bound limits the margin, or a cable length outside the limits.
"""

import math
from typing import NamedTuple

import numpy as np

from mss import ON_PULLEY_TOLERANCE, Scene, cables as cable_vectors, check_points, collision_parts

BOUND_WORDS = ("f_min binds: cable {cable} would go slack", "f_max binds: cable {cable} would be overloaded")


class Probe(NamedTuple):
    point: np.ndarray  # (3,) D [m]
    feasible: bool
    tension_margin: float  # [N]; -inf where no distribution exists
    causes: tuple[str, ...]  # why not feasible, most direct first (empty when feasible)

    def text(self) -> str:
        where = ", ".join(f"{c:.3f}" for c in self.point)
        if self.feasible:
            return f"D = ({where}) m: **feasible**, tension margin {self.tension_margin:.1f} N"
        return f"D = ({where}) m: **not feasible**: " + "; ".join(self.causes)


def explain_point(scene: Scene, point) -> Probe:
    """`check_points` at one D position [m], with its causes named by pulley and obstacle."""
    return explain_row(scene, check_points(scene, np.asarray(point, float).reshape(1, 3)), 0)


def explain_row(scene: Scene, checked, row: int) -> Probe:
    """The probe of point `row` of `checked`, a `check_points` result of `scene`."""
    point, result, mss = checked.points[row], checked, scene.mss
    pulleys = [p.name for p in mss.pulleys]
    obstacles = [o.name for o in scene.obstacles]
    causes = []
    part = int(result.collision.blocking_part[row])
    if part >= 0:
        kind = collision_parts(mss)[part].kind
        what = f"cable {pulleys[part]}" if kind == "cable" else {"platform": "the platform", "rod": "the coupling rod"}[kind]
        first = int(result.collision.blocking_obstacle[row])
        causes.append(f"{what} hits {obstacles[first]}")
        others = [obstacles[j] for j in np.flatnonzero(result.collision.blocked[row]) if j != first]
        if others:
            causes.append(f"also touching: {', '.join(others)}")
    if not result.kinematic_ok[row]:
        low, high = mss.cable_length_limits or (ON_PULLEY_TOLERANCE, math.inf)
        lengths = cable_vectors(mss.pulley_positions, point[None, :]).lengths[0]
        for name, length in zip(pulleys, lengths):
            if not low <= length <= high:
                causes.append(f"cable {name} length {length:.2f} m outside [{low}, {high}] m")
    margin = float(result.tension.margin[row])
    if not result.force_feasible[row]:
        if math.isinf(margin):
            causes.append("no tension distribution holds the suspension force here")
        else:
            cable = pulleys[int(result.tension.limiting_cable[row])]
            bound = BOUND_WORDS[int(result.tension.limiting_bound[row])].format(cable=cable)
            causes.append(f"tension margin {margin:.1f} N ({bound})")
    return Probe(point, bool(result.feasible[row]), margin, tuple(causes))
