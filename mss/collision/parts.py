"""The MSS as collision parts, and one obstacle's verdicts combined into a scene's result.

The MSS is a set of *parts*, each a solid that moves with point D (lab frame, [m]):

- part i = 0..m-1, cable i: a cylinder of radius `cable_radius` with flat ends, from D to pulley
  P_i (axis D -> P_i, length |P_i - D|);
- part m, the platform: a sphere of radius `platform_radius` centred on D;
- part m+1, the coupling rod (only when `coupling_diameter` is given and `coupling_offset > 0`):
  a cylinder of radius `coupling_diameter / 2` from D straight down to E = D - (0, 0, offset).

A D position collides with an obstacle when some part touches it (distance <= 0) or lies inside
it. Obstacles are solids: FCL primitives (box, cylinder, sphere) are solid, and a mesh obstacle,
which FCL only knows as a surface (BVHModel), also counts every part as colliding when D is
inside the closed mesh (`Shape.inside_surface`); a part wholly inside a mesh contains D, so that
one test covers every part.

Per obstacle a check gives one integer per point: the lowest-numbered part that collides with
it, or -1 (a *column*). `combine_obstacle_parts` turns the (N, n_obstacles) table of those into a
`CollisionResult`, where "first collision" means: `blocking_part` is the lowest part that collides
with any obstacle, `blocking_obstacle` the lowest-numbered obstacle that this part collides with;
`combine_columns` does the same column by column, without building the table.
"""

from typing import Literal, NamedTuple

import numpy as np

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
