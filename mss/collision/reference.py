"""The collision oracle: one point at a time, one python-fcl query per part and obstacle.

`collisions_reference` follows the model of `mss.collision.parts` literally (a Python loop over
points, a fresh request and result per query); the fast path (`mss.collision.fast`) is tested
against it.
"""

from typing import Callable

import numpy as np

from .fcl_queries import fcl_obstacle, fcl_part, inside_surface, objects_collide
from .parts import CollisionResult, as_points, collision_parts, combine_obstacle_parts


def collisions_reference(scene, points, progress: Callable[[int], None] | None = None) -> CollisionResult:
    """Collision at each position of D in `points` (N, 3) [m], one point at a time with FCL.

    progress: optional callable(n_done), called every few hundred points and at the end.
    """
    points = as_points(points)
    mss = scene.mss
    parts = collision_parts(mss)
    obstacles = scene.obstacles
    objects = [fcl_obstacle(obstacle) for obstacle in obstacles]
    inside = [inside_surface(obstacle, points) for obstacle in obstacles]
    table = np.full((len(points), len(obstacles)), -1, dtype=np.int64)
    for k, point in enumerate(points):
        part_objects = [fcl_part(part, mss, point) for part in parts]
        for j, obstacle_object in enumerate(objects):
            if inside[j][k]:
                table[k, j] = 0  # D inside a mesh: every part touches it, cable 0 first
                continue
            for part, part_object in zip(parts, part_objects):
                if objects_collide(part_object, obstacle_object):
                    table[k, j] = part.index
                    break
        if progress is not None and (k + 1) % 500 == 0:
            progress(k + 1)
    if progress is not None:
        progress(len(points))
    return combine_obstacle_parts(table)

