"""Which positions of D make the MSS collide with the lab's obstacles: the fast path.

Data form: positions of D as an (N, 3) float array in the lab frame [m]; per obstacle an (N,) int
array, the lowest-numbered colliding part or -1; for the scene a `CollisionResult`. The parts
(cables 0..m-1, platform sphere m, coupling rod m+1), what "collides" means and the python-fcl
oracle `collisions_reference` are in `mss.collision_reference`; the two share that module's
per-pair FCL query, and `collisions` is `obstacle_collisions` combined over the obstacles so a
layout search can cache each obstacle's column and recompute only the ones that moved.

Everything runs in the obstacle's body frame (points and pulleys moved by the inverse pose), so
per-mesh structures are built once per mesh and reused for every pose. Parts are tested in index
order and a point leaves the queue at its first colliding part. No Python loop over points, except
over the few "undecided" points, which get exactly the FCL query the reference makes.

Primitives (box, cylinder, sphere), analytic in float64:
- The signed distance to a box or cylinder is closed form and convex, so along a segment D -> F
  (F the pulley or E) it is a convex function of s in [0, 1]. Segments that miss the primitive's
  bounding box grown by the radius are free. For the rest a vectorised golden-section search
  brackets the minimum; with Lipschitz constant |F - D| it gives a certified lower bound (free if
  above r + PAD) and, evaluated on the inner stretch [r, l - r] from D, an upper bound (collides if
  below r - PAD). The flat-ended cylinder of radius r contains the capsule of the inner stretch
  and lies in the capsule of the whole segment, so both verdicts hold for the exact part. For a
  sphere obstacle the minimum is closed form.
- Platform: signed distance of D against r_platform +- PAD.
- Undecided (within PAD of the boundary, or where only the flat cylinder ends are near the
  obstacle) -> FCL.

Meshes (closed surfaces), embree rays (float32) made conservative:
- D inside the mesh (`mesh_contains_body`, the reference's own test) -> every part collides.
- A ray from D along each segment hitting the surface at guard < t < l - guard: the axis crosses
  the surface, a certain collision (this also covers a pulley inside the mesh).
- Shell: every triangle T is grown to a hexagonal prism (its edges pushed out by R in its plane,
  corners bevelled, +-R along the normal), R = part radius + SHELL_PAD. A prism contains T + ball(R)
  and lies within sqrt(3) R of T. A segment that comes within r of the surface passes through the
  inside of some prism, so a ray from D along it meets a prism face before the far end, unless
  the whole segment lies inside one prism: a candidate for FCL; no face met -> free.
- Near sets: voxel masks, built once per mesh and distance, holding every point within a distance
  of the surface (lattice samples of the surface, dilated; a superset, in float64). A segment can
  lie inside one prism only if both its ends are within T_seg = sqrt(3) R + NEAR_MARGIN of the
  surface: those go to FCL (for a cable, only when its pulley is that near). The platform goes
  to FCL where D is within r_platform + SHELL_PAD of the surface, and is free elsewhere.

Exact: whatever FCL says for undecided points (the reference's query), the analytic verdicts for
primitives (certified to PAD = 1e-5 m), the mesh verdicts except within about SHELL_PAD = 1e-4 m
of the surface, where embree's float32 could matter; the design keeps every such point on the FCL
side. Valid for body-frame coordinates up to ~100 m (float32 error ~1e-5 m there).
"""

import math

import numpy as np
import trimesh
from scipy import ndimage

from .collision_reference import (
    MIN_SEGMENT_LENGTH,
    CollisionResult,
    Part,
    as_points,
    collision_parts,
    collisions_reference,
    combine_obstacle_parts,
    fcl_obstacle,
    mesh_cache,
    mesh_contains_body,
    part_collides,
)

__all__ = ["CollisionResult", "collisions", "collisions_reference", "obstacle_collisions"]

PAD = 1e-5  # [m] band around an analytic verdict that is left to FCL
SHELL_PAD = 1e-4  # [m] growth of the mesh shell beyond the part radius (embree is float32)
NEAR_MARGIN = 1e-3  # [m] the near set reaches this far beyond the shell prisms
RAY_GUARD = 1e-5  # [m] (plus 1e-6 per metre of segment) a crossing this close to an end is left to FCL
GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0
GOLDEN_MAX_ITERATIONS = 60
GOLDEN_CHECK_EVERY = 4
NEAR_GRID_MAX_CELLS = 20_000_000
NEAR_GRID_MAX_SAMPLES = 5_000_000


def collisions(scene, points) -> CollisionResult:
    """Collision at each position of D in `points` (N, 3) [m] with the scene's obstacles."""
    points = as_points(points)
    table = np.full((len(points), len(scene.obstacles)), -1, dtype=np.int64)
    for j, obstacle in enumerate(scene.obstacles):
        table[:, j] = obstacle_collisions(obstacle, scene.mss, points)
    return combine_obstacle_parts(table)


def obstacle_collisions(obstacle, mss, points) -> np.ndarray:
    """(N,) int: the lowest part of `mss` that touches `obstacle` for D at `points`, or -1."""
    points = as_points(points)
    checker = _MeshChecker(obstacle, mss) if obstacle.kind == "mesh" else _PrimitiveChecker(obstacle, mss)
    result = np.full(len(points), -1, dtype=np.int64)
    pending = checker.prefilter(points, result)
    for part in collision_parts(mss):
        if len(pending) == 0:
            break
        hit = checker.part_hits(part, points, pending)
        result[pending[hit]] = part.index
        pending = pending[~hit]
    return result


# Points are held as columns (3, K) inside this module: numpy is ~10x faster on them than on
# (K, 3) rows, whose length-3 inner loops dominate at grid sizes.


def _norm(columns):
    return np.sqrt(_dot(columns, columns))


def _dot(first, second):
    return first[0] * second[0] + first[1] * second[1] + first[2] * second[2]


class _Checker:
    """One obstacle against the parts, for the points still pending (index arrays).

    Subclasses set `centre` (3,) and `bound` [m], a ball in the body frame holding the obstacle,
    and implement `decide(part, points, indices, start)` for the points that survive `cull`.
    """

    centre: np.ndarray
    bound: float

    def __init__(self, obstacle, mss):
        self.obstacle = obstacle
        self.mss = mss
        self._fcl_object = None
        transform = obstacle.transform
        self.rotation, self.translation = transform[:3, :3], transform[:3, 3]
        self.rod_body = -self.rotation.T @ np.array([0.0, 0.0, mss.coupling_offset])  # E - D, body frame

    def to_body(self, points_rows) -> np.ndarray:
        """Lab-frame points (K, 3) as body-frame columns (3, K)."""
        return self.rotation.T @ (np.ascontiguousarray(points_rows.T) - self.translation[:, None])

    def fcl_decide(self, part: Part, points: np.ndarray) -> np.ndarray:
        """(K,) bool by the reference's per-pair FCL query; `points` (K, 3) lab frame."""
        if self._fcl_object is None:
            self._fcl_object = fcl_obstacle(self.obstacle)
        return np.array([part_collides(part, self.mss, point, self._fcl_object) for point in points], dtype=bool)

    def prefilter(self, points, result) -> np.ndarray:
        """Settle what can be settled for all parts at once; return the pending point indices."""
        self.body = self.to_body(points)
        return np.arange(len(points))

    def far_end(self, part: Part, start: np.ndarray) -> np.ndarray:
        """(3, K) body-frame far end (pulley or E) of a segment part for body-frame D `start`."""
        if part.kind == "cable":
            return np.broadcast_to(self.to_body(part.pulley[None]), start.shape)
        return start + self.rod_body[:, None]

    def part_hits(self, part: Part, points, pending) -> np.ndarray:
        """(len(pending),) bool: `part` touches the obstacle for D at points[pending]."""
        hit = np.zeros(len(pending), dtype=bool)
        start = np.take(self.body, pending, axis=1)
        rows = self.cull(part, start)
        if len(rows):
            hit[rows] = self.decide(part, points, pending[rows], np.take(start, rows, axis=1))
        return hit

    def cull(self, part: Part, start: np.ndarray) -> np.ndarray:
        """Columns of `start` (body D) whose part may come within its radius of the bound ball.

        The dropped ones are certainly free of this obstacle for this part.
        """
        reach = self.bound + part.radius + SHELL_PAD
        offset = start - self.centre[:, None]
        distance2 = _dot(offset, offset)
        if part.kind == "platform":
            return np.flatnonzero(distance2 <= reach**2)
        if part.kind == "rod":  # |D - c| <= reach + |E - D| is necessary
            return np.flatnonzero(distance2 <= (reach + np.linalg.norm(self.rod_body)) ** 2)
        # cable: distance from the centre to the segment pulley -> D
        pulley = self.to_body(part.pulley[None])[:, 0]
        to_centre = self.centre - pulley
        axis = start - pulley[:, None]
        along = to_centre @ axis
        length2 = _dot(axis, axis)
        centre2 = to_centre @ to_centre
        with np.errstate(divide="ignore", invalid="ignore"):
            middle = centre2 - along**2 / length2
        segment2 = np.where(along <= 0, centre2, np.where(along >= length2, distance2, middle))
        return np.flatnonzero(segment2 <= reach**2)


class _PrimitiveChecker(_Checker):
    def __init__(self, obstacle, mss):
        super().__init__(obstacle, mss)
        kind = obstacle.kind
        self.centre = np.zeros(3)
        if kind == "box":
            self.half = np.array(obstacle.box, dtype=float) / 2
            self.signed_distance = lambda p: _box_signed_distance(p, self.half)
        elif kind == "cylinder":
            radius, half_length = obstacle.cylinder.radius, obstacle.cylinder.length / 2
            self.half = np.array([radius, radius, half_length])
            self.signed_distance = lambda p: _cylinder_signed_distance(p, radius, half_length)
        else:
            radius = obstacle.sphere.radius
            self.half = np.full(3, radius)
            self.signed_distance = lambda p: _norm(p) - radius
        self.bound = obstacle.sphere.radius if kind == "sphere" else float(np.linalg.norm(self.half))

    def decide(self, part: Part, points, indices, start) -> np.ndarray:
        radius = part.radius
        if part.kind == "platform":
            distance = self.signed_distance(start)
            hit, miss = distance < radius - PAD, distance > radius + PAD
        else:
            hit, miss = self._segment_verdicts(start, self.far_end(part, start), radius)
        undecided = np.flatnonzero(~hit & ~miss)
        if len(undecided):
            hit[undecided] = self.fcl_decide(part, points[indices[undecided]])
        return hit

    def _segment_verdicts(self, start, end, radius):
        """(hit, miss) certain verdicts for flat cylinders of `radius` from start to end (body)."""
        n = start.shape[1]
        axis = end - start
        length = _norm(axis)
        inner = length > 2 * radius
        safe = np.where(length > 0, length, 1.0)
        inner_lo = np.where(inner, radius / safe, 1.0)
        inner_hi = np.where(inner, 1.0 - radius / safe, 0.0)
        if self.obstacle.kind == "sphere":  # closed form: project the centre on the segment
            along = np.clip(-_dot(start, axis) / np.maximum(length**2, 1e-300), 0.0, 1.0)
            closest = self.signed_distance(start + along * axis)
            s_in = np.clip(along, inner_lo, inner_hi)
            inner_distance = self.signed_distance(start + s_in * axis)
            return inner & (inner_distance < radius - PAD), closest > radius + PAD
        hit = np.zeros(n, dtype=bool)
        miss = np.zeros(n, dtype=bool)
        s0, s1 = _segment_box_interval(start, axis, self.half + radius + PAD)
        near = s0 <= s1
        miss[~near] = True
        rows = np.flatnonzero(near)
        if len(rows):
            take = lambda array: np.take(array, rows, axis=-1)  # noqa: E731
            sub_hit, sub_miss = _golden_verdicts(
                self.signed_distance, take(start), take(axis), take(length), take(s0), take(s1),
                radius, take(inner_lo), take(inner_hi), take(inner),
            )
            hit[rows] = sub_hit
            miss[rows] = sub_miss
        return hit, miss


def _box_signed_distance(points, half):
    """Signed distance [m] of body-frame columns (3, K) to a box of half extents `half`."""
    excess = np.abs(points) - half[:, None]
    outside = _norm(np.maximum(excess, 0.0))
    return outside + np.minimum(np.maximum(np.maximum(excess[0], excess[1]), excess[2]), 0.0)


def _cylinder_signed_distance(points, radius, half_length):
    """Signed distance [m] of body-frame columns (3, K) to a z-axis cylinder centred at 0."""
    radial = np.hypot(points[0], points[1]) - radius
    axial = np.abs(points[2]) - half_length
    outside = np.hypot(np.maximum(radial, 0.0), np.maximum(axial, 0.0))
    return outside + np.minimum(np.maximum(radial, axial), 0.0)


def _segment_box_interval(start, axis, half):
    """[s0, s1] within [0, 1] where start + s axis (columns) lies in |x| <= half (s0 > s1: never).

    A segment lying exactly on a face plane of the box counts as missing it; the callers grow
    the box by PAD beyond anything that matters.
    """
    s0 = np.zeros(start.shape[1])
    s1 = np.ones(start.shape[1])
    with np.errstate(divide="ignore", invalid="ignore"):
        inverse = 1.0 / axis
        for c in range(3):
            t1 = (-half[c] - start[c]) * inverse[c]
            t2 = (half[c] - start[c]) * inverse[c]
            np.fmax(s0, np.fmin(t1, t2), out=s0)
            np.fmin(s1, np.fmax(t1, t2), out=s1)
    return s0, s1


def _golden_verdicts(signed_distance, start, axis, length, s0, s1, radius, inner_lo, inner_hi, inner):
    """Certified (hit, miss) for min over s of signed_distance(start + s axis) against radius.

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
            active, lo, hi, x1, x2, f1, f2, length, inner_lo, inner_hi, inner = (
                np.take(array, keep) for array in (active, lo, hi, x1, x2, f1, f2, length, inner_lo, inner_hi, inner)
            )
            start, axis = np.take(start, keep, axis=1), np.take(axis, keep, axis=1)
    return hit, miss


class _MeshChecker(_Checker):
    def __init__(self, obstacle, mss):
        super().__init__(obstacle, mss)
        self.mesh = obstacle.local_mesh()
        self.cache = mesh_cache(self.mesh)
        low, high = self.mesh.bounds
        self.low, self.high = np.asarray(low, dtype=float), np.asarray(high, dtype=float)
        self.centre = (self.low + self.high) / 2
        self.bound = float(np.linalg.norm(self.high - self.low) / 2)
        shell_radii = [part.radius + SHELL_PAD for part in collision_parts(mss) if part.kind != "platform"]
        # every point of a shell prism is within sqrt(3) R of the surface
        self.segment_near_distance = math.sqrt(3.0) * max(shell_radii) + NEAR_MARGIN
        self.platform_near_distance = mss.platform_radius + SHELL_PAD

    def near(self, distance, columns) -> np.ndarray:
        return _near_mask(self.mesh, self.cache, distance, columns)

    def prefilter(self, points, result) -> np.ndarray:
        """D inside the mesh: every part collides (cable 0 first); the rest stay pending."""
        super().prefilter(points, result)
        body = self.body
        in_box = np.flatnonzero(
            (body[0] >= self.low[0]) & (body[0] <= self.high[0]) & (body[1] >= self.low[1])
            & (body[1] <= self.high[1]) & (body[2] >= self.low[2]) & (body[2] <= self.high[2])
        )
        inside = np.zeros(len(points), dtype=bool)
        inside[in_box] = mesh_contains_body(self.mesh, np.take(body, in_box, axis=1).T)
        result[inside] = 0
        return np.flatnonzero(~inside)

    def decide(self, part: Part, points, indices, start) -> np.ndarray:
        hit = np.zeros(len(indices), dtype=bool)
        if part.kind == "platform":
            rows = np.flatnonzero(self.near(self.platform_near_distance, start))
        else:
            rows = self._segment_candidates(part, start, hit)
        if len(rows):
            hit[rows] = self.fcl_decide(part, points[indices[rows]])
        return hit

    def _segment_candidates(self, part, start, hit) -> np.ndarray:
        """Mark certain hits in `hit`; return the columns that FCL must decide.

        The shell rays from D miss a segment that comes within its radius of the surface only
        if the whole segment lies in one prism; then both ends are in the near set.
        """
        end = self.far_end(part, start)
        axis = end - start
        length = _norm(axis)
        shell_radius = part.radius + SHELL_PAD
        s0, s1 = _segment_box_interval(start - self.centre[:, None], axis, (self.high - self.low) / 2 + shell_radius)
        rays = np.flatnonzero((s0 <= s1) & (length > MIN_SEGMENT_LENGTH))
        origins = np.take(start, rays, axis=1).T
        directions = (np.take(axis, rays, axis=1) / length[rays]).T
        crossing = _first_hit_distance(self.mesh, origins, directions)
        guard = RAY_GUARD + 1e-6 * length[rays]
        certain = (crossing > guard) & (crossing < length[rays] - guard)
        hit[rays[certain]] = True
        if part.kind == "cable":
            both_near = np.zeros(len(hit), dtype=bool)
            if self.near(self.segment_near_distance, end[:, :1])[0]:  # the pulley is near the mesh
                both_near = self.near(self.segment_near_distance, start)
        else:
            both_near = self.near(self.segment_near_distance, start) & self.near(self.segment_near_distance, end)
        undecided = both_near & ~hit
        open_rays = ~certain & ~both_near[rays]
        rest = rays[open_rays]
        if len(rest):
            shell = _shell(self.mesh, self.cache, shell_radius)
            entry = _first_hit_distance(shell, origins[open_rays], directions[open_rays], conservative=True)
            undecided[rest[entry < length[rest] + RAY_GUARD]] = True
        return np.flatnonzero(undecided)


def _first_hit_distance(mesh: trimesh.Trimesh, origins, directions, conservative=False) -> np.ndarray:
    """(K,) distance along unit `directions` to the first triangle embree finds, inf if none.

    embree picks the triangle in float32; the distance is that triangle's plane in float64. A ray
    nearly parallel to the hit plane gets 0 when `conservative`, +inf otherwise.
    """
    distance = np.full(len(origins), np.inf)
    if len(origins) == 0:
        return distance
    triangle = np.asarray(mesh.ray.intersects_first(origins, directions))
    rows = np.flatnonzero(triangle >= 0)
    if len(rows) == 0:
        return distance
    normal = mesh.face_normals[triangle[rows]]
    corner = mesh.triangles[triangle[rows], 0]
    along = np.einsum("ij,ij->i", directions[rows], normal)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.einsum("ij,ij->i", corner - origins[rows], normal) / along
    grazing = np.abs(along) < 1e-9
    t = np.where(grazing, 0.0 if conservative else np.inf, np.maximum(t, 0.0))
    distance[rows] = t
    return distance


def _shell(mesh: trimesh.Trimesh, cache: dict, radius: float) -> trimesh.Trimesh:
    """Triangle soup of the hexagonal prisms of every face grown by `radius` (cached per mesh)."""
    key = ("shell", radius)
    if key not in cache:
        cache[key] = shell_prisms(np.asarray(mesh.triangles), radius)
    return cache[key]


def shell_prisms(triangles: np.ndarray, radius: float) -> trimesh.Trimesh:
    """Each triangle (F, 3, 3) grown to a convex prism holding triangle + ball(radius), as a soup.

    In the triangle's plane each edge is pushed out by `radius` and each corner is cut by the
    line tangent to the corner's circle, perpendicular to its bisector: a hexagon. The prism is
    that hexagon swept +-radius along the normal; every point of it is within sqrt(3) radius of
    the triangle. 20 triangles per input triangle.
    """
    v = triangles
    normal = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    edge = np.roll(v, -1, axis=1) - v  # edge j from corner j to j+1
    edge_unit = edge / np.linalg.norm(edge, axis=2, keepdims=True)
    outward = np.cross(edge_unit, normal[:, None, :])  # in-plane, away from the triangle
    incoming = np.roll(edge_unit, 1, axis=1)  # edge j-1, arriving at corner j
    incoming_out = np.roll(outward, 1, axis=1)
    cos_angle = np.clip(-np.einsum("fjk,fjk->fj", incoming, edge_unit), -1.0, 1.0)
    tangent = radius * np.tan((np.pi - np.arccos(cos_angle)) / 4)[..., None]
    after = v + radius * incoming_out + tangent * incoming  # on edge j-1's line, past corner j
    before = v + radius * outward - tangent * edge_unit  # on edge j's line, before corner j
    hexagon = np.stack([after, before], axis=2).reshape(len(v), 6, 3)
    lift = radius * normal[:, None, :]
    vertices = np.concatenate([hexagon + lift, hexagon - lift], axis=1)  # (F, 12, 3)
    cap = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 5]])
    k = np.arange(6)
    sides = np.concatenate(
        [np.stack([k, (k + 1) % 6, 6 + (k + 1) % 6], 1), np.stack([k, 6 + (k + 1) % 6, 6 + k], 1)]
    )
    local = np.concatenate([cap, cap[:, ::-1] + 6, sides])  # (20, 3)
    faces = (local[None] + 12 * np.arange(len(v))[:, None, None]).reshape(-1, 3)
    return trimesh.Trimesh(vertices.reshape(-1, 3), faces, process=False, validate=False)


def _near_mask(mesh, cache, distance, points) -> np.ndarray:
    """(N,) bool, true for every body-frame column (3, N) within `distance` of the surface (a
    superset)."""
    key = ("near", distance)
    if key not in cache:
        cache[key] = near_grid(np.asarray(mesh.triangles), distance)
    origin, pitch, grid = cache[key]
    index = np.floor((points - origin[:, None]) / pitch).astype(np.int64)
    shape = np.array(grid.shape)[:, None]
    inside = np.flatnonzero(np.all((index >= 0) & (index < shape), axis=0))
    near = np.zeros(points.shape[1], dtype=bool)
    near[inside] = grid[tuple(np.take(index, inside, axis=1))]
    return near


def near_grid(triangles: np.ndarray, distance: float):
    """(origin, pitch, mask): voxels (floor((p - origin) / pitch)) holding every point within
    `distance` of the triangles.

    The surface is sampled on a barycentric lattice with sub-triangle edges <= spacing, so every
    surface point is within `spacing` of a sample; a point within `distance` of the surface is
    within distance + spacing of a sample on every axis, i.e. at most k = ceil((distance +
    spacing) / pitch) cells away from the sample's cell; the sample cells are dilated by k.
    """
    low, high = triangles.reshape(-1, 3).min(axis=0), triangles.reshape(-1, 3).max(axis=0)
    longest = np.linalg.norm(triangles - np.roll(triangles, 1, axis=1), axis=2).max(axis=1)
    pitch = distance / 2
    while True:
        spacing = pitch  # k = ceil(distance / pitch + 1) = 3 cells at the starting pitch
        k = int(math.ceil((distance + spacing) / pitch))
        origin = low - (k + 1) * pitch
        shape = (np.ceil((high - origin) / pitch).astype(np.int64) + k + 2)
        divisions = np.maximum(np.ceil(longest / spacing).astype(np.int64), 1)
        samples = int(((divisions + 1) * (divisions + 2) // 2).sum())
        if np.prod(shape) <= NEAR_GRID_MAX_CELLS and samples <= NEAR_GRID_MAX_SAMPLES:
            break
        pitch *= 1.5
    occupied = np.zeros(tuple(shape), dtype=bool)
    for n in np.unique(divisions):
        i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
        keep = i + j <= n
        weights = np.stack([n - i[keep] - j[keep], i[keep], j[keep]], axis=1) / n  # (P, 3)
        group = triangles[divisions == n]
        for chunk in range(0, len(group), max(1, 200_000 // len(weights))):
            block = group[chunk : chunk + max(1, 200_000 // len(weights))]
            samples_xyz = np.matmul(weights[None], block).reshape(-1, 3)
            cells = np.floor((samples_xyz - origin) / pitch).astype(np.int64)
            occupied[tuple(cells.T)] = True
    mask = ndimage.maximum_filter(occupied, size=2 * k + 1, mode="constant", cval=False)
    return origin, pitch, mask
