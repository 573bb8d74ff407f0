"""Collision of the MSS with the lab's obstacles: the shared definitions and the python-fcl oracle.

The MSS is a set of *parts*, each a solid that moves with point D (lab frame, [m]):

- part i = 0..m-1, cable i: a cylinder of radius `cable_radius` with flat ends, from D to pulley
  P_i (axis D -> P_i, length |P_i - D|);
- part m, the platform: a sphere of radius `platform_radius` centred on D;
- part m+1, the coupling rod (only when `coupling_diameter` is given and `coupling_offset > 0`):
  a cylinder of radius `coupling_diameter / 2` from D straight down to E = D - (0, 0, offset).

A D position collides with an obstacle when some part touches it (distance <= 0) or lies inside
it. Obstacles are solids: FCL primitives (box, cylinder, sphere) are solid, and a mesh obstacle,
which FCL only knows as a surface (BVHModel), also counts every part as colliding when D is
inside the closed mesh (trimesh `contains`, embree); a part wholly inside a mesh contains D, so
that one test covers every part.

Per obstacle the check gives one integer per point: the lowest-numbered part that collides with
it, or -1. `combine_obstacle_parts` turns the (N, n_obstacles) table of those into a
`CollisionResult`, where "first collision" means: `blocking_part` is the lowest part that collides
with any obstacle, `blocking_obstacle` the lowest-numbered obstacle that this part collides with.

`collisions_reference` is the literal per-point oracle (a Python loop over points, one FCL query
per part and obstacle, a fresh request and result per query). `mss.collision` holds the fast path
and uses the same per-pair FCL query (`part_collides`) to settle the few points it cannot settle
analytically or by ray casting, so that the two agree wherever FCL is right.
"""

import math
from collections import OrderedDict
from typing import Callable, Literal, NamedTuple

import fcl
import numpy as np
import trimesh

PartKind = Literal["cable", "platform", "rod"]
MIN_SEGMENT_LENGTH = 1e-9  # [m]: a cable or rod shorter than this is modelled with this length


class CollisionResult(NamedTuple):
    """Collision of the MSS at N positions of D with a scene's obstacles.

    collision_free: (N,) bool, no part touches any obstacle.
    blocked: (N, n_obstacles) bool, obstacle j (scene order) touches some part at point k.
    blocking_part: (N,) int, the lowest-numbered colliding part (0..m-1 cable i, m platform
        sphere, m+1 coupling rod); -1 where free.
    blocking_obstacle: (N,) int, the lowest-numbered obstacle that `blocking_part` touches; -1
        where free.
    """

    collision_free: np.ndarray
    blocked: np.ndarray
    blocking_part: np.ndarray
    blocking_obstacle: np.ndarray


class Part(NamedTuple):
    """One solid of the MSS; `far_end` is the pulley (cable) or None (platform, rod)."""

    index: int
    kind: PartKind
    radius: float  # [m]
    pulley: np.ndarray | None = None  # (3,) lab frame [m], cables only


def collision_parts(mss) -> list[Part]:
    """The parts of `mss` in index order (cables, platform, then the rod if it has one)."""
    parts = [Part(i, "cable", mss.cable_radius, pulley) for i, pulley in enumerate(mss.pulley_positions)]
    parts.append(Part(len(parts), "platform", mss.platform_radius))
    if has_coupling_rod(mss):
        parts.append(Part(len(parts), "rod", mss.coupling_diameter / 2))
    return parts


def has_coupling_rod(mss) -> bool:
    return mss.coupling_diameter is not None and mss.coupling_offset > 0


def part_far_end(part: Part, mss, points: np.ndarray) -> np.ndarray | None:
    """(N, 3) other end of a segment part (pulley or E) for D at `points`; None for the platform."""
    if part.kind == "cable":
        return np.broadcast_to(part.pulley, points.shape)
    if part.kind == "rod":
        return points - np.array([0.0, 0.0, mss.coupling_offset])
    return None


def as_points(points) -> np.ndarray:
    """Validate positions of D: a finite (N, 3) float array."""
    points = np.asarray(points, dtype=float)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"points must have shape (N, 3), got {points.shape}")
    if not np.isfinite(points).all():
        raise ValueError("points must be finite (no NaN or infinity)")
    return points


def combine_obstacle_parts(parts: np.ndarray) -> CollisionResult:
    """Combine (N, n_obstacles) lowest colliding part per obstacle (-1 free) into a result."""
    parts = np.asarray(parts, dtype=np.int64)
    blocked = parts >= 0
    free = ~blocked.any(axis=1)
    lowest = np.where(blocked, parts, np.iinfo(np.int64).max).min(axis=1, initial=np.iinfo(np.int64).max)
    blocking_part = np.where(free, -1, lowest)
    hits_first = blocked & (parts == blocking_part[:, None])
    blocking_obstacle = np.where(free, -1, hits_first.argmax(axis=1) if parts.shape[1] else -1)
    return CollisionResult(free, blocked, blocking_part, blocking_obstacle)


# --- per-mesh cache --------------------------------------------------------------------------

_MESH_CACHE: "OrderedDict[int, tuple[trimesh.Trimesh, dict]]" = OrderedDict()
_MESH_CACHE_SIZE = 32


def mesh_cache(mesh: trimesh.Trimesh) -> dict:
    """A dict of derived structures for `mesh` (a read-only body-frame mesh from `load_mesh`).

    Keyed on the mesh object's identity; the entry holds the mesh so the identity stays unique
    while cached. Moving an obstacle does not change its mesh, so nothing is rebuilt.
    """
    key = id(mesh)
    entry = _MESH_CACHE.get(key)
    if entry is None or entry[0] is not mesh:
        entry = (mesh, {})
        _MESH_CACHE[key] = entry
        while len(_MESH_CACHE) > _MESH_CACHE_SIZE:
            _MESH_CACHE.popitem(last=False)
    _MESH_CACHE.move_to_end(key)
    return entry[1]


def mesh_bvh(mesh: trimesh.Trimesh) -> fcl.BVHModel:
    """The FCL surface model of `mesh`, built once per mesh."""
    cache = mesh_cache(mesh)
    if "bvh" not in cache:
        bvh = fcl.BVHModel()
        bvh.beginModel(len(mesh.vertices), len(mesh.faces))
        bvh.addSubModel(np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces, dtype=np.int32))
        bvh.endModel()
        cache["bvh"] = bvh
    return cache["bvh"]


def to_body(obstacle, points: np.ndarray) -> np.ndarray:
    """Lab-frame points (N, 3) in the obstacle's body frame."""
    transform = obstacle.transform
    return (points - transform[:3, 3]) @ transform[:3, :3]


def mesh_contains(obstacle, points: np.ndarray) -> np.ndarray:
    """(N,) bool: lab-frame `points` inside the closed mesh of a mesh obstacle."""
    return mesh_contains_body(obstacle.local_mesh(), to_body(obstacle, points))


def mesh_contains_body(mesh: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    """(N,) bool: body-frame `points` (N, 3) inside the closed `mesh` (trimesh `contains`, embree).

    Both implementations call this one function, so they agree on it; it is undefined within
    about 1e-6 m of the surface, where the platform sphere touches the surface anyway. (trimesh
    re-casts the rare point whose two parity rays disagree in a random direction, so such a
    point could in principle differ between two calls.)
    """
    if len(points) == 0:
        return np.zeros(0, dtype=bool)
    return np.asarray(mesh.contains(points), dtype=bool)


# --- FCL objects and the per-pair query ------------------------------------------------------


def fcl_obstacle(obstacle) -> fcl.CollisionObject:
    """The obstacle as an FCL object in the lab frame (primitive, or BVH surface for a mesh)."""
    kind = obstacle.kind
    if kind == "box":
        geometry = fcl.Box(*obstacle.box)
    elif kind == "cylinder":
        geometry = fcl.Cylinder(obstacle.cylinder.radius, obstacle.cylinder.length)
    elif kind == "sphere":
        geometry = fcl.Sphere(obstacle.sphere.radius)
    else:
        geometry = mesh_bvh(obstacle.local_mesh())
    transform = obstacle.transform
    return fcl.CollisionObject(geometry, fcl.Transform(transform[:3, :3], transform[:3, 3]))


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


# --- the reference ---------------------------------------------------------------------------


def collisions_reference(scene, points, progress: Callable[[int], None] | None = None) -> CollisionResult:
    """Collision at each position of D in `points` (N, 3) [m], one point at a time with FCL.

    progress: optional callable(n_done), called every few hundred points and at the end.
    """
    points = as_points(points)
    mss = scene.mss
    parts = collision_parts(mss)
    obstacles = scene.obstacles
    objects = [fcl_obstacle(obstacle) for obstacle in obstacles]
    inside = [
        mesh_contains(obstacle, points) if obstacle.kind == "mesh" else np.zeros(len(points), dtype=bool)
        for obstacle in obstacles
    ]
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
