"""Which positions of D make the MSS collide with the lab's obstacles: the fast path.

Data form: positions of D as an (N, 3) float array in the lab frame [m]; per obstacle an (N,) int
array, the lowest-numbered colliding part or -1; for the scene a `CollisionResult`. The parts
(cables 0..m-1, platform sphere m, coupling rod m+1), what "collides" means and the python-fcl
oracle `collisions_reference` are in `mss.collision_reference`; the two share that module's
per-pair FCL query, and `collisions` is `obstacle_collisions` combined over the obstacles so a
layout search can cache each obstacle's column and recompute only the ones that moved.

Everything runs in the obstacle's body frame (points and pulleys moved by the inverse pose), so
per-mesh structures are built once per mesh and reused for every pose. A point known to collide
with some part is not tested again for higher parts. No Python loop over points, except over the
few "undecided" points, which get exactly the FCL query the reference makes.

Culling, the same for every obstacle: the points are grouped once per point set into small
spatial blocks (a ball of radius b around each block's centre holds its points). A part of D can
touch the obstacle only if it meets the obstacle's body-frame bounding box grown by the part's
radius; a block is dropped when the same part placed at the block's centre misses the box grown
by b more (the part at any point of the block lies within b of it). Only the points of the
surviving blocks are looked at, so the cost follows the obstacle's shadow, not the grid.

Primitives (box, cylinder, sphere), analytic in float64:
- A segment D -> F (F the pulley or E) missing the bounding box grown by r + PAD is free; one
  whose axis passes through the solid shrunk by PAD (a box, or the box inscribed in a cylinder)
  collides. The signed distance to a box or cylinder is closed form and convex, so along the
  segment it is a convex function of s in [0, 1]: for the rest a vectorised golden-section
  search brackets the minimum; with Lipschitz constant |F - D| it gives a certified lower bound
  (free if above r + PAD) and, evaluated on the inner stretch [r, l - r] from D, an upper bound
  (collides if below r - PAD). The flat-ended cylinder of radius r contains the capsule of the
  inner stretch and lies in the capsule of the whole segment, so both verdicts hold for the
  exact part. For a sphere obstacle the minimum is closed form.
- Platform: signed distance of D against r_platform +- PAD.
- Undecided (within PAD of the boundary, or where only the flat cylinder ends are near the
  obstacle) -> FCL.

Meshes (closed surfaces), embree rays (float32) made conservative:
- Sides: a voxel grid per mesh, built once, whose cells near the surface are marked (the near
  set below); every unmarked cell lies wholly inside or wholly outside, decided per connected
  component by the reference's own `mesh_contains_body` at one cell centre. D in an inside cell
  collides with every part (cable 0 first). D inside the mesh but in a marked cell is caught by
  cable 0's crossing ray (below), unless the pulley is inside as well; a pulley inside the mesh
  makes its cable collide for every D (the cable crosses the surface, or D is inside), so with
  pulley i the lowest such, every point not decided by the parts before cable i gets cable i.
- Crossing: a ray along the axis of each segment from RAY_GUARD before D to RAY_GUARD past its
  far end that meets the surface: the axis comes within float32 error (~1e-6 m) of the surface,
  so the part touches the obstacle, or would if D moved by about RAY_GUARD. This also settles D
  lying on a face, the commonest FCL case before.
- Shell: every triangle T is grown to a hexagonal prism (its edges pushed out by R in its plane,
  corners bevelled, +-R along the normal, rims chamfered), R = part radius + SHELL_PAD. A prism
  contains T + ball(R) and lies within 1.48 R of T (see `shell_prisms`). A segment that comes
  within r of the surface passes through the inside of some prism, so a ray from D along it
  meets a prism face before the far end, unless the whole segment lies inside one prism: a
  candidate; no face met -> free.
- Generator lines: for each candidate, 12 lines parallel to its axis at radius r - PAD (inside the
  flat-ended cylinder, shortened by PAD at both ends) are cast; one that meets the surface proves
  a collision. This settles most grazing cables; the other candidates go to FCL.
- Near sets: voxel masks, built once per mesh and distance, holding every point within a distance
  of the surface (lattice samples of the surface, dilated; a superset, in float64). A segment can
  lie inside one prism only if both its ends are within T_seg = sqrt(3) R + NEAR_MARGIN (or the
  platform's distance, if larger: one grid then serves both) of the surface: those go to FCL
  (for a cable, only when its pulley is that near). The platform goes to FCL where D is within
  r_platform + SHELL_PAD of the surface, and is free elsewhere.

All segment parts (cables, rod) of one obstacle go through these steps together, in one set of
numpy calls and embree queries; FCL then runs in part order, only for a point and part that is
undecided while no lower part is known to collide.

Exact: whatever FCL says for undecided points (the reference's query), the analytic verdicts for
primitives (certified to PAD = 1e-5 m), the mesh verdicts except within about RAY_GUARD = 1e-5 m
of a contact boundary (crossing rays) and SHELL_PAD = 1e-4 m of the surface (shell rays), where
embree's float32 could matter (generator lines stay PAD inside the cylinder); the design keeps
every such point on the FCL side. Valid for body-frame coordinates up to ~100 m (embree works
relative to each mesh's bounding-box centre).
"""

import math
from collections import OrderedDict
from functools import lru_cache
from typing import NamedTuple

import numpy as np
import trimesh
from embreex import rtcore_scene
from embreex.mesh_construction import TriangleMesh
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

__all__ = ["CollisionResult", "collisions", "collisions_reference", "combine_columns", "obstacle_collisions"]

PAD = 1e-5  # [m] band around an analytic verdict that is left to FCL
SHELL_PAD = 1e-4  # [m] growth of the mesh shell beyond the part radius (embree is float32)
NEAR_MARGIN = 1e-3  # [m] the near set reaches this far beyond the shell prisms
RAY_GUARD = 1e-5  # [m] (plus 1e-6 per metre of segment) the rays reach this far past the segment ends
GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0
GOLDEN_MAX_ITERATIONS = 60
GOLDEN_CHECK_EVERY = 4
NEAR_GRID_MAX_CELLS = 20_000_000
NEAR_GRID_MAX_SAMPLES = 5_000_000
POINTS_PER_BLOCK = 8  # culling blocks: about this many points each
SIDE_OUTSIDE, SIDE_INSIDE, SIDE_NEAR = 0, 1, 2
NO_PART = np.iinfo(np.int64).max


def collisions(scene, points) -> CollisionResult:
    """Collision at each position of D in `points` (N, 3) [m] with the scene's obstacles."""
    point_set = PointSet(as_points(points), scene.mss)
    return combine_columns([point_set.obstacle_column(obstacle) for obstacle in scene.obstacles], len(point_set.rows))


def combine_columns(columns, n_points: int) -> CollisionResult:
    """`combine_obstacle_parts` of the table whose columns are `columns` (each (N,) int, the
    lowest colliding part per point or -1), without building the table: column by column."""
    if not columns:
        return combine_obstacle_parts(np.full((n_points, 0), -1, dtype=np.int64))
    columns = [np.asarray(column, dtype=np.int64) for column in columns]
    lowest = columns[0].view(np.uint64)  # -1 reads as the largest uint64, after every part
    for column in columns[1:]:
        lowest = np.minimum(lowest, column.view(np.uint64))
    blocking_part = lowest.view(np.int64)
    free = blocking_part < 0
    blocking_obstacle = np.full(n_points, -1, dtype=np.int64)
    for j in range(len(columns) - 1, -1, -1):  # the lowest obstacle written last
        blocking_obstacle[(columns[j] == blocking_part) & ~free] = j
    blocked = np.stack([column >= 0 for column in columns], axis=1)
    return CollisionResult(free, blocked, blocking_part, blocking_obstacle)


def obstacle_collisions(obstacle, mss, points) -> np.ndarray:
    """(N,) int: the lowest part of `mss` that touches `obstacle` for D at `points`, or -1.

    `points` may be a `PointSet` of `mss` (what `collisions` shares between obstacles).
    """
    if not isinstance(points, PointSet):
        points = PointSet(as_points(points), mss)
    return points.obstacle_column(obstacle)


# Points are held as columns (3, K) inside this module: numpy is ~10x faster on them than on
# (K, 3) rows, whose length-3 inner loops dominate at grid sizes.


def _norm(columns):
    return np.sqrt(_dot(columns, columns))


def _dot(first, second):
    return first[0] * second[0] + first[1] * second[1] + first[2] * second[2]


# --- the point set: columns, blocks and cables, shared by every obstacle --------------------


class Blocks(NamedTuple):
    """Points grouped into small boxes: `order[starts[b]:starts[b + 1]]` are block b's points."""

    order: np.ndarray  # (N,) point indices, block by block
    starts: np.ndarray  # (B + 1,) offsets into order
    centres: np.ndarray  # (3, B) [m] centre of each block's bounding box (lab frame)
    radii: np.ndarray  # (B,) [m] half diagonal of that box: every point is this close to the centre

    def points(self, mask) -> np.ndarray:
        """Indices of the points of the blocks where `mask` (B,) is true."""
        chosen = np.flatnonzero(mask)
        if len(chosen) == len(self.radii):
            return self.order
        first = self.starts[chosen]
        counts = self.starts[chosen + 1] - first
        total = int(counts.sum())
        if total == 0:
            return np.zeros(0, dtype=np.int64)
        offsets = np.repeat(first - (np.cumsum(counts) - counts), counts) + np.arange(total)
        return self.order[offsets]


def point_blocks(columns: np.ndarray, per_block: int = POINTS_PER_BLOCK) -> Blocks:
    """Group points (3, N) into cubic cells holding about `per_block` points each (flat axes
    get one layer of cells)."""
    n = columns.shape[1]
    if n == 0:
        return Blocks(np.zeros(0, np.int64), np.zeros(1, np.int64), np.zeros((3, 0)), np.zeros(0))
    low, high = columns.min(axis=1), columns.max(axis=1)
    extent = high - low
    spread = extent > 1e-12 * max(1.0, float(np.abs(columns).max()))
    if spread.any():
        edge = (np.prod(extent[spread]) * per_block / n) ** (1.0 / spread.sum())
    else:
        edge = 1.0
    cells = np.where(spread, np.floor(extent / edge).astype(np.int64) + 1, 1)
    index = np.where(spread[:, None], np.minimum(((columns - low[:, None]) / edge).astype(np.int64), cells[:, None] - 1), 0)
    key = (index[0] * cells[1] + index[1]) * cells[2] + index[2]
    order = np.argsort(key, kind="stable")
    sorted_key = key[order]
    starts = np.flatnonzero(np.r_[True, sorted_key[1:] != sorted_key[:-1]])
    ordered = columns[:, order]
    block_low = np.minimum.reduceat(ordered, starts, axis=1)
    block_high = np.maximum.reduceat(ordered, starts, axis=1)
    radii = _norm(block_high - block_low) / 2 * (1 + 1e-12) + 1e-12
    return Blocks(order, np.r_[starts, n], (block_low + block_high) / 2, radii)


_LAYOUTS: "OrderedDict[tuple, tuple]" = OrderedDict()
_LAYOUTS_SIZE = 8


def _frozen(array: np.ndarray) -> bool:
    """No view of `array`'s memory can write to it (every base down the chain is read-only)."""
    while isinstance(array, np.ndarray):
        if array.flags.writeable:
            return False
        array = array.base
    return array is None


def _layout(points: np.ndarray) -> tuple[np.ndarray, Blocks]:
    """(columns (3, N), blocks) of `points`; kept for frozen arrays (the shared grid points and
    their views), whose content cannot change under the same memory. An entry holds the array,
    so that memory stays its own while the entry lives."""
    if not _frozen(points):
        columns = np.ascontiguousarray(points.T)
        return columns, point_blocks(columns)
    key = (points.__array_interface__["data"][0], points.shape, points.strides)
    entry = _LAYOUTS.get(key)
    if entry is None:
        columns = np.ascontiguousarray(points.T)
        entry = (points, columns, point_blocks(columns))
        _LAYOUTS[key] = entry
        while len(_LAYOUTS) > _LAYOUTS_SIZE:
            _LAYOUTS.popitem(last=False)
    _LAYOUTS.move_to_end(key)
    return entry[1], entry[2]


class PointSet:
    """Positions of D (N, 3) [m] with what every obstacle's check shares: the points as columns
    and their culling blocks."""

    def __init__(self, points: np.ndarray, mss):
        self.rows = points
        self.mss = mss
        self.parts = collision_parts(mss)
        self.columns, self.blocks = _layout(points)

    def obstacle_column(self, obstacle) -> np.ndarray:
        checker = _MeshChecker(obstacle, self.mss) if obstacle.kind == "mesh" else _PrimitiveChecker(obstacle, self.mss)
        return checker.column(self)


# --- per obstacle ------------------------------------------------------------------------------


def _segment_box_interval(start, axis, half):
    """[s0, s1] within [0, 1] where start + s axis (columns) lies in |x| <= half (s0 > s1: never).

    `half` is (3,) or broadcasts against the columns. A segment lying exactly on a face plane of
    the box counts as missing it; the callers grow the box by PAD beyond anything that matters.
    An axis component of 0 gives +-inf (or NaN, ignored by fmax/fmin) for its slab.
    """
    half = np.asarray(half, dtype=float)
    if half.ndim == 1:
        half = half.reshape((3,) + (1,) * (np.ndim(start) - 1))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        inverse = 1.0 / axis
        t1 = (-half - start) * inverse
        t2 = (half - start) * inverse
    s0 = np.fmax(np.fmax.reduce(np.fmin(t1, t2), axis=0), 0.0)
    s1 = np.fmin(np.fmin.reduce(np.fmax(t1, t2), axis=0), 1.0)
    return s0, s1


class _Checker:
    """One obstacle against the parts of the MSS, for a `PointSet`.

    Subclasses set the body-frame bounding box (`centre`, `half` (3,) [m]) and implement
    `segment_verdicts(part_of, start, axis, radius)` for the segment parts (cables, rod) and
    `platform_verdicts(start)`, each giving (certain hit, undecided) masks for body-frame D and
    the vectors to the far ends (columns (3, K)) of the candidates that survive the culling. All
    segment parts of an obstacle go through one pass (numpy's per-call cost is paid once, not
    per part); the undecided go to FCL in part order, only where no lower part is already known
    to collide. `prepare` may settle points before the parts and limit the parts to check.
    """

    centre: np.ndarray
    half: np.ndarray

    def __init__(self, obstacle, mss):
        self.obstacle = obstacle
        self.mss = mss
        self._fcl_object = None
        transform = obstacle.transform
        self.rotation, self.translation = transform[:3, :3], transform[:3, 3]
        self.rod_body = -self.rotation.T @ np.array([0.0, 0.0, mss.coupling_offset])  # E - D, body frame
        self.pulleys_body = self.to_body(mss.pulley_positions.T)  # (3, m)

    def to_body(self, columns) -> np.ndarray:
        """Lab-frame columns (3, K) in the body frame."""
        return self.rotation.T @ (columns - self.translation[:, None])

    def fcl_decide(self, part: Part, rows: np.ndarray) -> np.ndarray:
        """(K,) bool by the reference's per-pair FCL query; `rows` (K, 3) lab-frame D."""
        if self._fcl_object is None:
            self._fcl_object = fcl_obstacle(self.obstacle)
        return np.array([part_collides(part, self.mss, point, self._fcl_object) for point in rows], dtype=bool)

    def prepare(self, points: "PointSet", result: np.ndarray, centres: np.ndarray) -> int:
        """Settle what can be settled before the parts; return how many parts to check."""
        return len(points.parts)

    def column(self, points: "PointSet") -> np.ndarray:
        n = len(points.rows)
        result = np.full(n, -1, dtype=np.int64)
        if n == 0:
            return result
        centres = self.to_body(points.blocks.centres) - self.centre[:, None]  # block centres, box frame
        limit = self.prepare(points, result, centres)
        parts = points.parts[:limit]
        lowest = np.full(n, NO_PART, dtype=np.int64)  # the lowest part known to collide
        lowest[result >= 0] = result[result >= 0]
        undecided = []  # (part, point indices) for FCL
        segments = [part for part in parts if part.kind != "platform"]
        if segments:
            point, part_of, start, axis, radius = self._segment_candidates(points, segments, centres, lowest)
            if len(point):
                hit, open_ = self.segment_verdicts(part_of, start, axis, radius)
                for part in sorted(segments, key=lambda p: -p.index):  # lowest part written last
                    mine = part_of == part.index
                    lowest[point[hit & mine]] = np.minimum(lowest[point[hit & mine]], part.index)
                    undecided.append((part, point[open_ & mine]))
        platform = [part for part in parts if part.kind == "platform"]
        if platform:
            part = platform[0]
            mask = (np.abs(centres) <= self.half[:, None] + (part.radius + SHELL_PAD + points.blocks.radii)[None, :]).all(axis=0)
            point = points.blocks.points(mask)
            point = point[lowest[point] > part.index]
            if len(point):
                hit, open_ = self.platform_verdicts(self.to_body(np.take(points.columns, point, axis=1)), part.radius)
                lowest[point[hit]] = part.index
                undecided.append((part, point[open_]))
        for part, point in sorted(undecided, key=lambda entry: entry[0].index):
            point = point[lowest[point] > part.index]
            if len(point):
                hit = self.fcl_decide(part, points.rows[point])
                lowest[point[hit]] = part.index
        if limit < len(points.parts):
            lowest = np.minimum(lowest, limit)  # cable `limit` has its pulley inside the obstacle
        return np.where(lowest == NO_PART, -1, lowest)

    def _segment_candidates(self, points, segments, centres, lowest):
        """The (point, part) pairs whose segment part may come within reach of the box.

        Returns point indices (K,), part indices (K,), body-frame D (3, K), the vectors to the
        far ends (3, K) and the part radii (K,) [m].
        """
        radii = points.blocks.radii
        cables = [part for part in segments if part.kind == "cable"]
        chosen, labels = [], []
        if cables:
            index = np.array([part.index for part in cables])
            pulleys = (self.pulleys_body[:, index] - self.centre[:, None])[:, :, None]  # (3, c, 1)
            reach = self.half[:, None, None] + (cables[0].radius + SHELL_PAD + radii)[None, None, :]
            s0, s1 = _segment_box_interval(pulleys, centres[:, None, :] - pulleys, reach)
            for part, mask in zip(cables, s0 <= s1):
                chosen.append(points.blocks.points(mask))
                labels.append(part.index)
        for part in segments:
            if part.kind == "rod":
                reach = self.half[:, None] + (part.radius + SHELL_PAD + radii)[None, :]
                s0, s1 = _segment_box_interval(centres, self.rod_body[:, None], reach)
                chosen.append(points.blocks.points(s0 <= s1))
                labels.append(part.index)
        part_of = np.concatenate([np.full(len(c), label, dtype=np.int64) for c, label in zip(chosen, labels)])
        point = np.concatenate(chosen)
        keep = lowest[point] > part_of
        point, part_of = point[keep], part_of[keep]
        start = self.to_body(np.take(points.columns, point, axis=1))
        m = len(self.mss.pulleys)
        far = np.take(np.concatenate([self.pulleys_body, np.zeros((3, len(points.parts) - m))], axis=1), part_of, axis=1)
        is_rod = part_of > m
        far[:, is_rod] = start[:, is_rod] + self.rod_body[:, None]
        radius = np.array([part.radius for part in points.parts])[part_of]
        return point, part_of, start, far - start, radius


class _PrimitiveChecker(_Checker):
    def __init__(self, obstacle, mss):
        super().__init__(obstacle, mss)
        kind = obstacle.kind
        self.centre = np.zeros(3)
        if kind == "box":
            self.half = np.array(obstacle.box, dtype=float) / 2
            self.core = self.half - PAD
            self.signed_distance = lambda p: _box_signed_distance(p, self.half)
        elif kind == "cylinder":
            radius, half_length = obstacle.cylinder.radius, obstacle.cylinder.length / 2
            self.half = np.array([radius, radius, half_length])
            self.core = np.array([radius / math.sqrt(2.0), radius / math.sqrt(2.0), half_length]) - PAD
            self.signed_distance = lambda p: _cylinder_signed_distance(p, radius, half_length)
        else:
            radius = obstacle.sphere.radius
            self.half = np.full(3, radius)
            self.core = None
            self.signed_distance = lambda p: _norm(p) - radius

    def platform_verdicts(self, start, radius):
        distance = self.signed_distance(start)
        hit, miss = distance < radius - PAD, distance > radius + PAD
        return hit, ~hit & ~miss

    def segment_verdicts(self, part_of, start, axis, radius):
        hit, miss = self._segment_verdicts(start, axis, _norm(axis), radius)
        return hit, ~hit & ~miss

    def _segment_verdicts(self, start, axis, length, radius):
        """(hit, miss) certain verdicts for flat cylinders of `radius` (K,) from start along axis."""
        n = start.shape[1]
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
        s0, s1 = _segment_box_interval(start, axis, self.half[:, None] + (radius + PAD)[None, :])
        near = s0 <= s1
        miss[~near] = True
        c0, c1 = _segment_box_interval(start, axis, np.maximum(self.core, 0.0))
        hit[near & (c0 <= c1) & (length > MIN_SEGMENT_LENGTH)] = True  # the axis runs through the solid
        rows = np.flatnonzero(near & ~hit)
        if len(rows) == 0:
            return hit, miss
        take = lambda array: np.take(array, rows, axis=-1)  # noqa: E731
        if self.obstacle.kind == "box":  # closed form: the distance to the box
            start, axis, radius = take(start), take(axis), take(radius)
            whole = _segment_box_distance(start, axis, self.half)
            inner_start = start + take(inner_lo) * axis
            inner_part = _segment_box_distance(inner_start, (take(inner_hi) - take(inner_lo)) * axis, self.half)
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


def _box_edges(half):
    """The 12 edges of the box |x| <= half as (start (3, 12, 1), vector (3, 12, 1))."""
    return _box_edges_of(tuple(float(h) for h in half))


@lru_cache(maxsize=64)
def _box_edges_of(half):
    starts, vectors = [], []
    for k in range(3):
        i, j = [axis for axis in range(3) if axis != k]
        for a in (-1.0, 1.0):
            for b in (-1.0, 1.0):
                corner = np.zeros(3)
                corner[k], corner[i], corner[j] = -half[k], a * half[i], b * half[j]
                vector = np.zeros(3)
                vector[k] = 2 * half[k]
                starts.append(corner)
                vectors.append(vector)
    return np.array(starts).T[:, :, None], np.array(vectors).T[:, :, None]


def _segment_box_distance(start, axis, half):
    """Distance [m] from each segment start -> start + axis (columns (3, K), body frame) to the
    solid box |x| <= half: 0 where the segment meets the box, else the smallest of its ends'
    distances to the box and its distances to the 12 edges (a closest point of the box to a
    segment that misses it lies on an edge, unless an end's closest point does as well)."""
    s0, s1 = _segment_box_interval(start, axis, half)
    ends = np.minimum(_box_signed_distance(start, half), _box_signed_distance(start + axis, half))
    q, e = _box_edges(half)
    p, d = start[:, None, :], axis[:, None, :]  # (3, 1, K) against edges (3, 12, 1)
    r = p - q
    a = _dot(d, d)  # (1, K)
    e2 = _dot(e, e)  # (12, 1)
    f = _dot(e, r)
    c = _dot(d, r)
    b = _dot(d, e)
    denominator = a * e2 - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(denominator > 1e-300, np.clip((b * f - c * e2) / denominator, 0.0, 1.0), 0.0)
        t = (b * s + f) / e2
        s = np.where(t < 0, np.clip(-c / a, 0.0, 1.0), np.where(t > 1, np.clip((b - c) / a, 0.0, 1.0), s))
        s = np.where(a > 0, s, 0.0)
    t = np.clip((b * s + f) / e2, 0.0, 1.0)
    gap = r + s * d - t * e
    edges = np.sqrt(_dot(gap, gap)).min(axis=0)
    return np.where(s0 <= s1, 0.0, np.minimum(np.maximum(ends, 0.0), edges))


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


class _MeshChecker(_Checker):
    def __init__(self, obstacle, mss):
        super().__init__(obstacle, mss)
        self.mesh = obstacle.local_mesh()
        self.cache = mesh_cache(self.mesh)
        low, high = self.mesh.bounds
        low, high = np.asarray(low, dtype=float), np.asarray(high, dtype=float)
        self.centre = (low + high) / 2
        self.half = (high - low) / 2
        shell_radii = [part.radius + SHELL_PAD for part in collision_parts(mss) if part.kind != "platform"]
        self.platform_near_distance = mss.platform_radius + SHELL_PAD
        # every point of a shell prism is within sqrt(3) R of the surface; a larger distance is a
        # superset too, and the platform's (usually larger) lets one near grid serve both
        self.segment_near_distance = max(math.sqrt(3.0) * max(shell_radii) + NEAR_MARGIN, self.platform_near_distance)

    def near(self, distance, columns) -> np.ndarray:
        return _near_mask(self.mesh, self.cache, distance, columns)

    def prepare(self, points, result, centres) -> int:
        """D in an inside cell: every part collides (cable 0 first). A pulley inside the mesh:
        its cable collides wherever no lower part does (returns that cable's index)."""
        inside_pulleys = np.flatnonzero(mesh_contains_body(self.mesh, self.pulleys_body.T))
        limit = int(inside_pulleys[0]) if len(inside_pulleys) else len(points.parts)
        if limit == 0:
            return 0
        blocks = (np.abs(centres) <= self.half[:, None] + points.blocks.radii[None, :]).all(axis=0)
        indices = points.blocks.points(blocks)
        start = self.to_body(np.take(points.columns, indices, axis=1))
        in_box = np.flatnonzero((np.abs(start - self.centre[:, None]) <= self.half[:, None]).all(axis=0))
        side = _side(self.mesh, self.cache, self.platform_near_distance, np.take(start, in_box, axis=1))
        result[indices[in_box[side == SIDE_INSIDE]]] = 0
        return limit

    def platform_verdicts(self, start, radius):
        """No certain hit (D inside is settled before); undecided where D is near the surface."""
        reach = self.half[:, None] + self.platform_near_distance
        near_box = np.flatnonzero((np.abs(start - self.centre[:, None]) <= reach).all(axis=0))
        undecided = np.zeros(start.shape[1], dtype=bool)
        undecided[near_box[self.near(self.platform_near_distance, np.take(start, near_box, axis=1))]] = True
        return np.zeros(start.shape[1], dtype=bool), undecided

    def segment_verdicts(self, part_of, start, axis, radius):
        """(certain hit, undecided) for segment parts from body-frame D `start` along `axis`.

        The shell rays from D miss a segment that comes within its radius of the surface only
        if the whole segment lies in one prism; then both ends are in the near set.
        """
        n = start.shape[1]
        hit = np.zeros(n, dtype=bool)
        length = _norm(axis)
        s0, s1 = _segment_box_interval(start - self.centre[:, None], axis, self.half[:, None] + (radius + SHELL_PAD)[None, :])
        rays = np.flatnonzero((s0 <= s1) & (length > MIN_SEGMENT_LENGTH))
        origins = np.take(start, rays, axis=1)
        reach = np.take(length, rays)
        directions = np.take(axis, rays, axis=1) / reach
        guard = RAY_GUARD + 1e-6 * reach
        crossing = _ray_scene(self.mesh, self.cache).any_hit(origins - guard * directions, directions, reach + 2 * guard)
        hit[rays[crossing]] = True
        m = len(self.mss.pulleys)
        pulley_near = self.near(self.segment_near_distance, self.pulleys_body)
        is_rod = part_of > m
        check = np.flatnonzero(is_rod | pulley_near[np.minimum(part_of, m - 1)])  # cables: only when the pulley is near
        both_near = np.zeros(n, dtype=bool)
        if len(check):
            near = self.near(self.segment_near_distance, np.take(start, check, axis=1))
            rods = is_rod[check]
            if rods.any():
                ends = np.take(start, check[rods], axis=1) + np.take(axis, check[rods], axis=1)
                near[rods] &= self.near(self.segment_near_distance, ends)
            both_near[check] = near
        undecided = both_near & ~hit
        open_rays = ~crossing & ~both_near[rays]
        for shell_radius in np.unique(radius[rays[open_rays]]):
            group = np.flatnonzero(open_rays & (radius[rays] == shell_radius))
            shell = _shell_scene(self.mesh, self.cache, float(shell_radius) + SHELL_PAD)
            entered = shell.any_hit(origins[:, group], directions[:, group], reach[group] + guard[group])
            undecided[rays[group[entered]]] = True
        rows = np.flatnonzero(undecided & (length > 4 * PAD))
        if len(rows):
            touched = _generator_hits(_ray_scene(self.mesh, self.cache), np.take(start, rows, axis=1),
                                      np.take(axis, rows, axis=1), length[rows], radius[rows])
            hit[rows[touched]] = True
        return hit, undecided & ~hit


GENERATOR_LINES = 12  # lines on the cable's side tested by `_generator_hits`


def _generator_hits(scene: "RayScene", start, axis, length, radius) -> np.ndarray:
    """(K,) bool, certain: a line parallel to the axis at radius r - PAD inside the flat-ended
    cylinder (start, start + axis, `radius` (K,)) meets the surface, so the cylinder touches it.

    GENERATOR_LINES lines around the axis, each shortened by PAD at both ends, so embree's float32
    error cannot move a hit outside the cylinder. Decides a grazing part that cuts into a flat
    face by more than r (1 - cos(pi / lines)) (3.4% of r for 12 lines), into a right-angle
    edge by more than 29% of r at worst; the rest goes to FCL.
    """
    direction = axis / length
    helper = np.where(np.abs(direction[0]) < 0.9, 0.0, 1.0)  # e_x, or e_y when the axis is near x
    first = (1 - helper) * np.stack([np.zeros_like(helper), direction[2], -direction[1]])  # d x e_x
    first += helper * np.stack([-direction[2], np.zeros_like(helper), direction[0]])  # d x e_y
    first /= _norm(first)
    second = np.stack([
        direction[1] * first[2] - direction[2] * first[1],
        direction[2] * first[0] - direction[0] * first[2],
        direction[0] * first[1] - direction[1] * first[0],
    ])
    angles = 2 * np.pi * np.arange(GENERATOR_LINES) / GENERATOR_LINES
    offsets = (radius - PAD)[None, None, :] * (np.cos(angles)[:, None, None] * first[None] + np.sin(angles)[:, None, None] * second[None])
    origins = (start[None] + offsets + PAD * direction[None]).transpose(1, 0, 2).reshape(3, -1)
    directions = np.broadcast_to(direction[:, None, :], (3, GENERATOR_LINES, direction.shape[1])).reshape(3, -1)
    reach = np.broadcast_to(length - 2 * PAD, (GENERATOR_LINES, len(length))).reshape(-1)
    return scene.any_hit(origins, directions, reach).reshape(GENERATOR_LINES, -1).any(axis=0)


# --- per-mesh structures (built once per mesh, kept in `mesh_cache`) ----------------------------


class RayScene:
    """An embree scene of a triangle soup; float32 relative to its bounding-box centre."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray):
        vertices = np.asarray(vertices, dtype=float)
        self.origin = (vertices.min(axis=0) + vertices.max(axis=0)) / 2
        self._vertices = np.ascontiguousarray(vertices - self.origin, dtype=np.float32)
        self._faces = np.ascontiguousarray(faces, dtype=np.int32)
        self.scene = rtcore_scene.EmbreeScene(robust=True)
        TriangleMesh(scene=self.scene, vertices=self._vertices, indices=self._faces)

    def any_hit(self, origins: np.ndarray, directions: np.ndarray, reach: np.ndarray) -> np.ndarray:
        """(K,) bool: the ray from each origin (3, K) along each unit direction (3, K) meets a
        triangle within `reach` (K,) [m]."""
        if origins.shape[1] == 0:
            return np.zeros(0, dtype=bool)
        relative = np.ascontiguousarray((origins - self.origin[:, None]).T, dtype=np.float32)
        unit = np.ascontiguousarray(directions.T, dtype=np.float32)
        return self.scene.run(relative, unit, dists=np.ascontiguousarray(reach, dtype=np.float32), query="OCCLUDED") >= 0


def _ray_scene(mesh: trimesh.Trimesh, cache: dict) -> RayScene:
    if "rays" not in cache:
        cache["rays"] = RayScene(mesh.vertices, mesh.faces)
    return cache["rays"]


def _shell_scene(mesh: trimesh.Trimesh, cache: dict, radius: float) -> RayScene:
    """Embree scene of the hexagonal prisms of every face grown by `radius` (cached per mesh)."""
    key = ("shell", radius)
    if key not in cache:
        shell = shell_prisms(np.asarray(mesh.triangles), radius)
        cache[key] = RayScene(shell.vertices, shell.faces)
    return cache[key]


CHAMFER = math.tan(math.pi / 8)  # the chamfered prisms' short push, as a share of the radius


def shell_prisms(triangles: np.ndarray, radius: float) -> trimesh.Trimesh:
    """Each triangle (F, 3, 3) grown to a convex prism holding triangle + ball(radius), as a soup.

    In the triangle's plane each edge is pushed out by p and each corner is cut by the line
    tangent to the corner's circle of radius p, perpendicular to its bisector: a hexagon H(p).
    The prism stacks H(c r) at +r along the normal, H(r) at +c r, H(r) at -c r and H(c r) at -r
    (c = tan(pi / 8)): the hexagonal prism H(r) x [-r, r] with its rims chamfered by planes at
    45 degrees, each at distance r from the triangle's edge or corner it faces. Every bounding
    plane is at distance r from the triangle, so the prism holds triangle + ball(r); every point
    of it is within 1.48 r of the triangle (sqrt(2 + c^2) r at a sliver corner; 1.08 r beside an
    edge, where the unchamfered prism reached sqrt(2) r, so fewer grazing cables are left to FCL).
    44 triangles per input triangle.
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
    tangent = np.tan((np.pi - np.arccos(cos_angle)) / 4)[..., None]
    after = incoming_out + tangent * incoming  # per unit push: on edge j-1's line, past corner j
    before = outward - tangent * edge_unit  # on edge j's line, before corner j
    corner = np.repeat(v, 2, axis=1)  # (F, 6, 3): the corner each hexagon vertex belongs to
    push = np.stack([after, before], axis=2).reshape(len(v), 6, 3)
    up = normal[:, None, :]
    short = CHAMFER * radius
    rings = [
        corner + short * push + radius * up,
        corner + radius * push + short * up,
        corner + radius * push - short * up,
        corner + short * push - radius * up,
    ]
    vertices = np.concatenate(rings, axis=1)  # (F, 24, 3)
    cap = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 5]])
    k = np.arange(6)
    strips = [
        np.concatenate([np.stack([6 * r + k, 6 * r + (k + 1) % 6, 6 * (r + 1) + (k + 1) % 6], 1),
                        np.stack([6 * r + k, 6 * (r + 1) + (k + 1) % 6, 6 * (r + 1) + k], 1)])
        for r in range(3)
    ]
    local = np.concatenate([cap, cap[:, ::-1] + 18, *strips])  # (44, 3)
    faces = (local[None] + 24 * np.arange(len(v))[:, None, None]).reshape(-1, 3)
    return trimesh.Trimesh(vertices.reshape(-1, 3), faces, process=False, validate=False)


def _cells(grid_entry, points):
    """Flat cell index of body-frame columns (3, N) in a voxel grid, -1 outside it."""
    origin, pitch, grid = grid_entry[:3]
    index = np.floor((points - origin[:, None]) / pitch).astype(np.int64)
    shape = grid.shape
    inside = (index[0] >= 0) & (index[0] < shape[0]) & (index[1] >= 0) & (index[1] < shape[1]) & (index[2] >= 0) & (index[2] < shape[2])
    flat = (index[0] * shape[1] + index[1]) * shape[2] + index[2]
    return np.where(inside, flat, -1)


def _near_mask(mesh, cache, distance, points) -> np.ndarray:
    """(N,) bool, true for every body-frame column (3, N) within `distance` of the surface (a
    superset)."""
    key = ("near", distance)
    if key not in cache:
        cache[key] = near_grid(np.asarray(mesh.triangles), distance)
    if points.shape[1] == 0:
        return np.zeros(0, dtype=bool)
    flat = _cells(cache[key], points)
    near = np.take(cache[key][2].ravel(), np.maximum(flat, 0))
    return near & (flat >= 0)


def _side(mesh, cache, distance, points) -> np.ndarray:
    """(N,) SIDE_INSIDE, SIDE_OUTSIDE or SIDE_NEAR (within `distance` of the surface, a superset)
    for body-frame columns (3, N)."""
    key = ("side", distance)
    if key not in cache:
        if ("near", distance) not in cache:
            cache[("near", distance)] = near_grid(np.asarray(mesh.triangles), distance)
        origin, pitch, near = cache[("near", distance)]
        cache[key] = (origin, pitch, side_grid(mesh, origin, pitch, near))
    if points.shape[1] == 0:
        return np.zeros(0, dtype=np.uint8)
    flat = _cells(cache[key], points)
    side = np.take(cache[key][2].ravel(), np.maximum(flat, 0))
    return np.where(flat >= 0, side, SIDE_OUTSIDE)


def side_grid(mesh, origin, pitch, near) -> np.ndarray:
    """uint8 voxel grid: SIDE_NEAR on the `near` cells, else the side of the mesh the cell is on.

    A cell outside `near` holds no surface point, and neither does a box of such cells that
    share faces, so each face-connected component lies on one side: decided by
    `mesh_contains_body` at one cell centre of the component (far from the surface).
    """
    labels, count = ndimage.label(~near)
    if count == 0:
        return np.full(near.shape, SIDE_NEAR, dtype=np.uint8)
    flat = labels.ravel()
    if count <= 32:  # the usual case (outside, inside, a few pockets): one pass per component
        first = np.array([np.argmax(flat == label) for label in range(1, count + 1)])
    else:
        first = np.unique(flat, return_index=True)[1][1:]  # label 0 (near cells) comes first
    representatives = np.stack(np.unravel_index(first, near.shape), axis=1)
    centres = origin + (representatives + 0.5) * pitch
    inside = np.r_[False, mesh_contains_body(mesh, centres)]
    side = np.where(inside[labels], SIDE_INSIDE, SIDE_OUTSIDE).astype(np.uint8)
    side[near] = SIDE_NEAR
    return side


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
