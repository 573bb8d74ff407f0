"""Geometric constraints on a layout, checked before it is evaluated: floor, keep-out, clearance.

Each applies to the movable obstacles only (those the experiment's search names). A check
returns the first broken constraint and by how much (metres), so the optimiser's penalty can
steer back; cheapest first: floor, keep_out, clearance.
"""

from typing import NamedTuple

import fcl
import numpy as np

from mss import Scene, fcl_obstacle


class Violation(NamedTuple):
    constraint: str  # "floor", "keep_out" or "clearance"
    amount: float  # m


def _floor(obstacle, floor) -> float:
    """How far [m] the obstacle's footprint leaves the floor rectangle (0 inside)."""
    xy = obstacle.world_mesh().vertices[:, :2]
    below = np.asarray(floor.min) - xy.min(axis=0)
    above = xy.max(axis=0) - np.asarray(floor.max)
    return float(max(0.0, below.max(), above.max()))


def _keep_out(obstacle_object, obstacle, box) -> float:
    """Overlap depth [m] of the obstacle with a keep-out box (0 if they do not touch)."""
    low, high = np.asarray(box.min), np.asarray(box.max)
    region = fcl.CollisionObject(fcl.Box(*(high - low)), fcl.Transform((low + high) / 2))
    if not fcl.collide(obstacle_object, region, fcl.CollisionRequest(), fcl.CollisionResult()):
        return 0.0
    bounds = obstacle.world_mesh().bounds
    overlap = np.minimum(bounds[1], high) - np.maximum(bounds[0], low)
    return float(max(overlap.min(), 1e-6))


def _distance(first, second) -> float:
    """FCL distance [m] between two objects, 0 where they touch."""
    distance = fcl.distance(first, second, fcl.DistanceRequest(), fcl.DistanceResult())
    return max(float(distance), 0.0)


def first_violation(layout: Scene, movable: list[str], constraints) -> Violation | None:
    """The first geometric constraint `layout` breaks, or None."""
    if constraints.floor is not None:
        for name in movable:
            amount = _floor(layout.obstacle(name), constraints.floor)
            if amount > 0:
                return Violation("floor", amount)
    objects = {o.name: fcl_obstacle(o) for o in layout.obstacles}
    for box in constraints.keep_out:
        for name in movable:
            amount = _keep_out(objects[name], layout.obstacle(name), box)
            if amount > 0:
                return Violation("keep_out", amount)
    if constraints.clearance is not None:
        for name in movable:
            for other in layout.obstacles:
                if other.name == name:
                    continue
                gap = _distance(objects[name], objects[other.name])
                if gap < constraints.clearance:
                    return Violation("clearance", constraints.clearance - gap)
    return None
