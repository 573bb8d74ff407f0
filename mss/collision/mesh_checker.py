"""The collision fast path for mesh obstacles (closed surfaces): embree rays made conservative.

- Sides: a voxel grid per mesh, built once, whose cells near the surface are marked (the near
  set below); every unmarked cell lies wholly inside or wholly outside, decided per connected
  component by the reference's own `MeshShape.contains` at one cell centre. D in an inside cell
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

The structures are in `mss.collision.mesh_structures`, kept with the loaded mesh.
"""

import math

import numpy as np

from ..geometry import norm_columns, segment_box_interval
from .checker import PAD, SHELL_PAD, ObstacleChecker
from .mesh_structures import SIDE_INSIDE, RayScene, near_mask, ray_scene, shell_scene, side
from .parts import MIN_SEGMENT_LENGTH, collision_parts

NEAR_MARGIN = 1e-3  # [m] the near set reaches this far beyond the shell prisms
RAY_GUARD = 1e-5  # [m] (plus 1e-6 per metre of segment) the rays reach this far past the segment ends
GENERATOR_LINES = 12  # lines on the cable's side tested by `_generator_hits`


class MeshChecker(ObstacleChecker):
    def __init__(self, obstacle, mss):
        super().__init__(obstacle, mss)
        shell_radii = [part.radius + SHELL_PAD for part in collision_parts(mss) if part.kind != "platform"]
        self.platform_near_distance = mss.platform_radius + SHELL_PAD
        # every point of a shell prism is within sqrt(3) R of the surface; a larger distance is a
        # superset too, and the platform's (usually larger) lets one near grid serve both
        self.segment_near_distance = max(math.sqrt(3.0) * max(shell_radii) + NEAR_MARGIN, self.platform_near_distance)

    def near(self, distance, columns) -> np.ndarray:
        return near_mask(self.shape, distance, columns)

    def prepare(self, points, result, centres) -> int:
        """D in an inside cell: every part collides (cable 0 first). A pulley inside the mesh:
        its cable collides wherever no lower part does (returns that cable's index)."""
        inside_pulleys = np.flatnonzero(self.shape.contains(self.pulleys_body.T))
        limit = int(inside_pulleys[0]) if len(inside_pulleys) else len(points.parts)
        if limit == 0:
            return 0
        blocks = (np.abs(centres) <= self.half[:, None] + points.blocks.radii[None, :]).all(axis=0)
        indices = points.blocks.points(blocks)
        start = self.to_body(np.take(points.columns, indices, axis=1))
        in_box = np.flatnonzero((np.abs(start - self.centre[:, None]) <= self.half[:, None]).all(axis=0))
        sides = side(self.shape, self.platform_near_distance, np.take(start, in_box, axis=1))
        result[indices[in_box[sides == SIDE_INSIDE]]] = 0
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
        length = norm_columns(axis)
        s0, s1 = segment_box_interval(start - self.centre[:, None], axis, self.half[:, None] + (radius + SHELL_PAD)[None, :])
        rays = np.flatnonzero((s0 <= s1) & (length > MIN_SEGMENT_LENGTH))
        origins = np.take(start, rays, axis=1)
        reach = np.take(length, rays)
        directions = np.take(axis, rays, axis=1) / reach
        guard = RAY_GUARD + 1e-6 * reach
        crossing = ray_scene(self.shape).any_hit(origins - guard * directions, directions, reach + 2 * guard)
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
            shell = shell_scene(self.shape, float(shell_radius) + SHELL_PAD)
            entered = shell.any_hit(origins[:, group], directions[:, group], reach[group] + guard[group])
            undecided[rays[group[entered]]] = True
        rows = np.flatnonzero(undecided & (length > 4 * PAD))
        if len(rows):
            touched = _generator_hits(ray_scene(self.shape), np.take(start, rows, axis=1),
                                      np.take(axis, rows, axis=1), length[rows], radius[rows])
            hit[rows[touched]] = True
        return hit, undecided & ~hit



def _generator_hits(scene: RayScene, start, axis, length, radius) -> np.ndarray:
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
    first /= norm_columns(first)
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
