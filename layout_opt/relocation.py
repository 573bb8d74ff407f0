"""Relocation effort of a layout against the experiment's baseline [m]: how much the lab must move.

Per obstacle, the largest distance that any corner of its bounding box in its own frame travels
between the baseline pose and the layout's pose (so a pure turn about its origin still costs what
its far corners travel); per pulley, its displacement. The effort is the sum over every obstacle
and pulley, so an unmoved one adds nothing and the baseline's effort is 0.
"""

import itertools

import numpy as np

from mss import Obstacle, Scene, transform_points


def local_box(obstacle: Obstacle) -> tuple[np.ndarray, np.ndarray]:
    """(min, max) [m] of the obstacle's bounding box in its own frame (primitives exactly)."""
    if obstacle.kind == "box":
        half = np.asarray(obstacle.box, float) / 2
    elif obstacle.kind == "cylinder":
        half = np.array([obstacle.cylinder.radius, obstacle.cylinder.radius, obstacle.cylinder.length / 2])
    elif obstacle.kind == "sphere":
        half = np.full(3, obstacle.sphere.radius)
    else:
        low, high = obstacle.local_mesh().bounds
        return np.asarray(low, float), np.asarray(high, float)
    return -half, half


def box_corners(low, high) -> np.ndarray:
    """(8, 3) corners of the axis-aligned box [low, high]."""
    return np.array(list(itertools.product(*zip(low, high))), float)


class RelocationEffort:
    """The relocation effort [m] of layouts against `baseline`, for the obstacles named `movable`.

    The corners are computed once (a mesh obstacle's file is read here, not per layout); an
    obstacle not in `movable` is taken as unmoved.
    """

    def __init__(self, baseline: Scene, movable: list[str]):
        self.baseline = baseline
        self.corners = {name: box_corners(*local_box(baseline.obstacle(name))) for name in movable}

    def __call__(self, layout: Scene) -> float:
        return float(sum(self.parts(layout).values()))

    def parts(self, layout: Scene) -> dict[str, float]:
        """Name -> effort [m] of each obstacle and pulley that moved."""
        parts = {}
        for name, corners in self.corners.items():
            before = transform_points(self.baseline.obstacle(name).transform, corners)
            after = transform_points(layout.obstacle(name).transform, corners)
            travel = float(np.linalg.norm(after - before, axis=1).max())
            if travel > 0:
                parts[name] = travel
        before = {p.name: np.asarray(p.position, float) for p in self.baseline.mss.pulleys}
        for pulley in layout.mss.pulleys:
            shift = float(np.linalg.norm(np.asarray(pulley.position, float) - before[pulley.name]))
            if shift > 0:
                parts[f"pulley {pulley.name}"] = shift
        return parts
