"""The per-pair FCL queries both collision implementations make, and obstacles as FCL objects.

A part (`mss.collision.parts`) for D at one point becomes an FCL object; an obstacle becomes one
by asking its shape (`mss.shapes`) for its FCL geometry, placed at its pose. `part_collides` is
the query the reference makes for every point and the fast path for the few it cannot settle.
"""

import math

import fcl
import numpy as np

from .parts import MIN_SEGMENT_LENGTH, Part


def to_body(obstacle, points: np.ndarray) -> np.ndarray:
    """Lab-frame points (N, 3) in the obstacle's body frame."""
    transform = obstacle.transform
    return (points - transform[:3, 3]) @ transform[:3, :3]


def inside_surface(obstacle, points: np.ndarray) -> np.ndarray:
    """(N,) bool: lab-frame `points` inside the obstacle where FCL's model is a surface only (a
    mesh); never for a solid primitive."""
    return obstacle.shape.inside_surface(to_body(obstacle, points))


def fcl_obstacle(obstacle) -> fcl.CollisionObject:
    """The obstacle as an FCL object in the lab frame (primitive, or BVH surface for a mesh)."""
    transform = obstacle.transform
    return fcl.CollisionObject(obstacle.shape.fcl_geometry(), fcl.Transform(transform[:3, :3], transform[:3, 3]))


def quaternion_z_to(direction) -> np.ndarray:
    """Unit quaternion (w, x, y, z) rotating +z onto the unit vector `direction`."""
    x, y, z = direction
    w = 1.0 + z
    if w < 1e-12:  # direction is -z: half a turn about x
        return np.array([0.0, 1.0, 0.0, 0.0])
    scale = 1.0 / math.sqrt(w * w + x * x + y * y)
    return np.array([w * scale, -y * scale, x * scale, 0.0])


def fcl_cylinder(start, end, radius: float) -> fcl.CollisionObject:
    """A flat-ended cylinder of `radius` [m] with its axis from `start` to `end` (lab frame)."""
    (sx, sy, sz), (ex, ey, ez) = start, end
    ax, ay, az = ex - sx, ey - sy, ez - sz
    length = math.sqrt(ax * ax + ay * ay + az * az)
    direction = (ax / length, ay / length, az / length) if length > 0 else (0.0, 0.0, 1.0)
    geometry = fcl.Cylinder(radius, max(length, MIN_SEGMENT_LENGTH))
    centre = np.array([(sx + ex) / 2, (sy + ey) / 2, (sz + ez) / 2])
    return fcl.CollisionObject(geometry, fcl.Transform(quaternion_z_to(direction), centre))


def fcl_part(part: Part, mss, point: np.ndarray) -> fcl.CollisionObject:
    """Part `part` as an FCL object for D at `point` (3,)."""
    if part.kind == "platform":
        return fcl.CollisionObject(fcl.Sphere(part.radius), fcl.Transform(np.asarray(point, dtype=float)))
    x, y, z = (float(c) for c in point)
    if part.kind == "cable":
        return fcl_cylinder((x, y, z), part.pulley.tolist(), part.radius)
    return fcl_cylinder((x, y, z), (x, y, z - mss.coupling_offset), part.radius)


def objects_collide(first: fcl.CollisionObject, second: fcl.CollisionObject) -> bool:
    """FCL says the two touch; a fresh request and result per query (a reused one stays true)."""
    return fcl.collide(first, second, fcl.CollisionRequest(), fcl.CollisionResult()) > 0


def part_collides(part: Part, mss, point: np.ndarray, obstacle_object: fcl.CollisionObject) -> bool:
    """The per-pair FCL query both implementations make (surface only for meshes)."""
    return objects_collide(fcl_part(part, mss, point), obstacle_object)

