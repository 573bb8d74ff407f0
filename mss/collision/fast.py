"""Which positions of D make the MSS collide with the lab's obstacles: the fast path.

Data form: positions of D as an (N, 3) float array in the lab frame [m]; per obstacle an (N,) int
column, the lowest-numbered colliding part or -1; for the scene a `CollisionResult`. `collisions`
is `obstacle_collisions` combined over the obstacles, so a layout search can keep each obstacle's
column and recompute only the ones that moved.

Each obstacle is checked by the checker of its shape: `MeshChecker` for a mesh (embree rays,
`mss.collision.mesh_checker`), `PrimitiveChecker` for every other shape (analytic, from the
shape's signed distance, `mss.collision.primitives`); both share the culling and the per-part
steps of `mss.collision.checker`, and hand the few undecided points to the reference's FCL query.

Exact: whatever FCL says for undecided points (the reference's query), the analytic verdicts for
primitives (certified to PAD = 1e-5 m), the mesh verdicts except within about RAY_GUARD = 1e-5 m
of a contact boundary (crossing rays) and SHELL_PAD = 1e-4 m of the surface (shell rays), where
embree's float32 could matter (generator lines stay PAD inside the cylinder); the design keeps
every such point on the FCL side. Valid for body-frame coordinates up to ~100 m (embree works
relative to each mesh's bounding-box centre).
"""

import numpy as np

from ..shapes import MeshShape
from .culling import PointSet
from .mesh_checker import MeshChecker
from .parts import CollisionResult, as_points, combine_columns
from .primitives import PrimitiveChecker


def collisions(scene, points) -> CollisionResult:
    """Collision at each position of D in `points` (N, 3) [m] with the scene's obstacles."""
    point_set = PointSet(as_points(points), scene.mss)
    return combine_columns([obstacle_column(obstacle, point_set) for obstacle in scene.obstacles], len(point_set.rows))


def obstacle_collisions(obstacle, mss, points) -> np.ndarray:
    """(N,) int: the lowest part of `mss` that touches `obstacle` for D at `points`, or -1.

    `points` may be a `PointSet` of `mss` (what `collisions` shares between obstacles).
    """
    if not isinstance(points, PointSet):
        points = PointSet(as_points(points), mss)
    return obstacle_column(obstacle, points)


def obstacle_column(obstacle, points: PointSet) -> np.ndarray:
    """The column of `obstacle` for a `PointSet`, by the checker of its shape."""
    checker = MeshChecker if isinstance(obstacle.shape, MeshShape) else PrimitiveChecker
    return checker(obstacle, points.mss).column(points)
