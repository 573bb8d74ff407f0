"""Collision of the MSS with the lab's obstacles: the python-fcl reference and the fast path.

Modules, in the order data flows through them:
- `parts`: the MSS as collision parts (cables, platform, rod), `CollisionResult`, and how
  per-obstacle columns combine;
- `fcl_queries`: parts and obstacles as FCL objects, the per-pair query both paths make;
- `reference`: `collisions_reference`, one point at a time (the oracle);
- `fast`: `collisions` and `obstacle_collisions`, the vectorised path, which dispatches each
  obstacle to the checker of its shape;
- `culling` (points in spatial blocks), `checker` (the steps shared by every obstacle),
  `primitives` (analytic verdicts), `mesh_checker` (embree rays) and `mesh_structures` (what a
  mesh's checks build once, kept with the loaded mesh).

Obstacle shapes themselves (bounds, signed distances, FCL geometry) are in `mss.shapes`.
"""

from .culling import PointSet
from .fast import collisions, obstacle_collisions
from .fcl_queries import fcl_obstacle, inside_surface, objects_collide, quaternion_z_to
from .parts import CollisionResult, collision_parts, combine_columns, combine_obstacle_parts, has_coupling_rod
from .reference import collisions_reference

__all__ = [
    "CollisionResult",
    "PointSet",
    "collision_parts",
    "collisions",
    "collisions_reference",
    "combine_columns",
    "combine_obstacle_parts",
    "fcl_obstacle",
    "has_coupling_rod",
    "inside_surface",
    "obstacle_collisions",
    "objects_collide",
    "quaternion_z_to",
]
