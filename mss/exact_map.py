"""The exact collision map W_c of fixed pulleys: one closed mesh, independent of any grid.

Data form: convex pieces as vertex arrays (k, 3) in the lab frame [m]; solids as manifold3d
`Manifold`s; the result an `ExactCollisionMap` holding a closed, outward-wound `trimesh.Trimesh`
clipped to the workspace box, its volume [m^3] and the stated bounds.

What is built (DESIGN.md, collision paragraph). With the pulleys fixed, a position D collides
with obstacle O when

- cable i touches O: the segment D -> P_i comes within the cable radius r_c of O, i.e. D lies in
  the *shadow* of O + ball(r_c) cast by a point light at P_i, the set
  {P_i + t (x - P_i) : x in O + ball(r_c), t >= 1}, which contains the grown obstacle itself;
- the platform sphere touches O: D in O + ball(r_p);
- the coupling rod (if `coupling_diameter` is set and the offset is positive) touches O: D in
  O + Z, Z the vertical cylinder of the rod radius from 0 up to +offset (the rod hangs from D);

W_c is the union of these sets over cables and obstacles, intersected with the workspace box.

How. Every obstacle is cut into convex pieces C by its shape (`mss.shapes`: a box is one piece;
a cylinder is a prism on a polygon that contains its circle; a sphere is a polytope that contains
it; a mesh is cut exactly into convex pieces by planes through its reflex edges,
`mss.convex_decomposition`; the polytopes and manifold3d plumbing are in `mss.solids`). For convex C and a
convex polytope Q containing the ball, C + Q = hull(vertices of C + vertices of Q). The shadow of
a convex K from P (P outside K) is convex too, and hull(K, P + T (K - P)) is exactly its part
{P + t (x - P) : x in K, 1 <= t <= T}, which holds every shadow point within R of P once
T >= R / dist(P, K): so every piece gives one convex hull per cable, clipped to the box. The union of all of them (manifold3d, a balanced tree in space-filling-curve
order) is the map, and its volume is the mesh's exact volume. A piece that lies in the shadow of a
bigger piece from a pulley adds nothing to that cable's union and is left out
(`mss.shadow_culling`; on the bundled lab a quarter of the CPU time). A piece that the plane cutting
cannot make convex is handled per triangle instead: for a closed mesh X and P outside,
shadow(X + Q) is the union of the shadows of tri + Q over the triangles that face P (or are edge
on), and X + Q = X plus the union of tri + Q over all triangles; both exact.

What is exact and the conservative bound. The map is exact for the obstacle meshes as given and
for capsule-shaped cables, except that every ball and circle is replaced by a polytope that
contains it: the ball of radius r by an icosphere scaled so that its faces are at distance r
from the centre, whose vertices are at most r + `GROWTH_TOLERANCE` from it (the coarsest of
subdivisions 1..5 that is fine enough; for the bundled lab's 10 mm cable that is 0.18 mm, for its
25 mm platform 0.45 mm); a circle likewise by a regular polygon. So, with W(r_c, r_p, r_rod)
the true set for those radii and delta the stated excess (`ExactCollisionMap.excess`, each at most
GROWTH_TOLERANCE = 0.5 mm unless a ball is too big for subdivision 5):

    W(r_c, r_p, r_rod) within the box  <=  map  <=  W(r_c + delta_c, r_p + delta_p, r_rod + delta_rod)

with cylinder and sphere obstacles grown by their own delta_o. In D space the platform and rod
parts are off by at most their delta; a cable shadow by at most delta_c |D - P| / |x - P| (x where
the cable meets the obstacle), reported as `d_space_bound` (the worst such lever over the box).
Convex pieces of a mesh stand for themselves by their hulls: a piece counts as convex when no
edge bends inwards by more than `REFLEX_TOLERANCE` (1 um; the float32 noise of mesh files) and
its hull adds at most that mean thickness, or, where plane cutting cannot go on (slivers at
junctions), when its hull lies within `HULL_TOLERANCE` (50 um) of it at HULL_SAMPLES sampled
points; the largest such distance is reported as the obstacle's excess. Everything else is
handled per triangle, exactly.

The cables of the reference (`mss.collision.reference`) are flat-ended cylinders; the capsule
used here differs only by its two end caps: the cap at D lies inside the platform sphere when
r_p >= r_c (otherwise the map is conservative there by r_c), and the cap at P_i matters only
when P_i is within r_c of an obstacle, in which case every D collides anyway in this model (the
map is then the whole box, flagged by `pulley_blocked`).

Cost (bundled lab, 2 cores, `experiments/exact_map_convergence.py`): about 30 s cold, 20-25 s
with the meshes' decomposition cached (it is kept with each mesh, so a moved obstacle reuses
it), against about 20 ms for the grid fast path `mss.collision.collisions`: the exact map is for
the final maps of a chosen layout, not for the optimiser's inner loop. The cost grows with the
pieces: the bench's tilted torus is cut into 48 (the planes that halve its notches' angles; 874
with face planes alone), the lab's mockup satellite into about 300.
"""

import math
import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field

import manifold3d as m3d
import numpy as np
import trimesh

from .collision import has_coupling_rod
from .solids import (
    GROWTH_TOLERANCE,
    SolidError,
    box_solid,
    containing_ball,
    containing_polygon,
    hull,
    manifold_arrays,
    minkowski_points,
    to_manifold,
    union_solids,
)
from .shadow_culling import occluded
from .timing import Stopwatch

FAR_MARGIN = 1.01  # the far copy of a shadow lies 1 % beyond the farthest box corner
PARALLEL_FROM = 200  # grown pieces from which the per-cable unions run in worker processes
OUTPUT_TOLERANCE = 1e-6  # [m] manifold3d simplification of the final mesh (merges coplanar faces)
BRIDGE = 2e-4  # [m] half-size of the boxes that join a solid touching itself along an edge
OUTPUT_GROWTH = OUTPUT_TOLERANCE + BRIDGE * math.sqrt(3)  # [m] how far `output_mesh` may reach beyond its solid
MAX_BRIDGE_ROUNDS = 8


@dataclass(frozen=True)
class ExactCollisionMap:
    """W_c as a closed mesh clipped to the workspace box, with its exact volume and bounds.

    mesh: closed, outward-wound triangle mesh in the lab frame [m] (empty if W_c is empty), its
        vertices float32 values so that it reads back closed from STL (`output_mesh`).
    volume: [m^3] of the mesh, exact for it.
    excess: [m] how far each stated radius may be exceeded: "cable", "platform", "rod" and
        "obstacle:<name>" for primitives replaced by polytopes and for meshes whose nearly convex
        pieces stand as their hulls (absent: exact, e.g. a box).
    d_space_bound: [m] per cable, the largest distance in D space by which its shadow may exceed
        the true one (the cable's and obstacles' excess times the lever |D - P| / |x - P|, bounded
        over the box).
    pulley_blocked: indices of cables whose pulley lies in a grown obstacle (map = whole box).
    pieces: convex pieces per obstacle and "per_triangle" pieces used.
    timings: seconds per stage.
    """

    mesh: trimesh.Trimesh
    volume: float
    excess: dict
    d_space_bound: dict
    pulley_blocked: tuple
    pieces: dict
    timings: dict = field(default_factory=dict, compare=False)

    @property
    def over_reach(self) -> float:
        """[m] how far a point of the map may lie from a colliding D: the largest cable bound, the
        platform's and rod's excess (with the obstacles'), and what `output_mesh` may add."""
        obstacle = max([value for key, value in self.excess.items() if key.startswith("obstacle:")], default=0.0)
        at_d = [self.excess[key] + obstacle for key in ("platform", "rod") if key in self.excess]
        return max([*self.d_space_bound.values(), *at_d], default=0.0) + OUTPUT_GROWTH

    def contains(self, points) -> np.ndarray:
        """(N,) bool: points inside the map (embree; undefined within ~1e-6 m of its surface)."""
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        if len(self.mesh.faces) == 0:
            return np.zeros(len(points), dtype=bool)
        return np.asarray(self.mesh.contains(points), dtype=bool)

    def surface_distance(self, points) -> np.ndarray:
        """(N,) unsigned distance [m] from each point to the map's surface (inf if it is empty)."""
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        if len(self.mesh.faces) == 0:
            return np.full(len(points), np.inf)
        _, distance, _ = trimesh.proximity.closest_point(self.mesh, points)
        return np.asarray(distance, dtype=float)


# --- obstacles as convex pieces ---------------------------------------------------------------


@dataclass
class ObstaclePieces:
    """An obstacle as convex pieces in the lab frame [m].

    convex: vertex arrays (k, 3), each the vertices of one convex piece.
    triangles: (n, 3, 3) faces of the parts that plane cutting left non-convex (`leftovers`,
        closed meshes as (vertices, faces)), outward by their winding; handled per triangle.
    excess: [m] how far the pieces may exceed the true obstacle (a cylinder's polygon; a mesh's
        nearly convex pieces taken as their hulls, sampled).
    sphere_radius: [m] for a sphere obstacle (grown as one ball about `centre`), else None.
    """

    name: str
    convex: list
    triangles: np.ndarray
    leftovers: list
    excess: float = 0.0
    sphere_radius: float | None = None
    centre: np.ndarray | None = None



def obstacle_pieces(obstacle, tolerance: float = GROWTH_TOLERANCE) -> ObstaclePieces:
    """Convex pieces of one scene obstacle in the lab frame: its shape's body-frame pieces moved
    to its pose (a mesh is decomposed once, kept with the loaded mesh, so moving it costs only a
    transform)."""
    transform = obstacle.transform
    rotation, origin = transform[:3, :3], transform[:3, 3]

    def to_lab(points):
        return np.asarray(points, float) @ rotation.T + origin

    body = obstacle.shape.convex_pieces(tolerance)
    leftovers = [(to_lab(vertices), faces) for vertices, faces in body.leftovers]
    triangles = np.concatenate([vertices[faces] for vertices, faces in leftovers]) if leftovers else np.zeros((0, 3, 3))
    centre = origin.copy() if body.sphere_radius is not None else None
    return ObstaclePieces(obstacle.name, [to_lab(v) for v in body.convex], triangles, leftovers, body.excess, body.sphere_radius, centre)



# --- the sets for each part (pure functions of arrays: they also run in worker processes) -------


def grown_hull(points) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Hull of `points`: (vertices (k, 3), unit face normals (f, 3), offsets (f,)), n . x <= h inside."""
    vertices, faces = manifold_arrays(hull(points))
    triangles = vertices[faces]
    normals = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    norms = np.linalg.norm(normals, axis=1)
    keep = norms > 1e-18
    normals = normals[keep] / norms[keep, None]
    return vertices, normals, np.einsum("ij,ij->i", normals, triangles[keep, 0])


def pulley_clearance(normals, offsets, pulley) -> float:
    """max_f (n_f . P - h_f) [m]: a lower bound on dist(P, K) for a convex K; <= 0 if P is in K."""
    return float(np.max(normals @ np.asarray(pulley, float) - offsets))


def shadow_points(vertices, normals, offsets, pulley, reach: float) -> np.ndarray | None:
    """Points whose hull is the shadow of the convex K (hull of `vertices`) from `pulley`, out to `reach`.

    None if the pulley lies in K (every D is in its shadow). The points are K's vertices and
    P + T (v - P) with T = reach / s, s = `pulley_clearance` <= dist(P, K): each shadow point within
    `reach` of P is P + t (x - P) with x in K and 1 <= t <= reach / |x - P| <= T, and the shadow of
    a convex set is convex.
    """
    pulley = np.asarray(pulley, float)
    clearance = pulley_clearance(normals, offsets, pulley)
    if clearance <= 1e-12:
        return None
    scale = max(reach / clearance, 1.0) * FAR_MARGIN
    return np.vstack([vertices, pulley + scale * (vertices - pulley)])


def cable_union(task) -> tuple:
    """Union of the shadows cast from one pulley, clipped to the box: a worker's job.

    task: (pieces, pulley, reach, box_min, box_max); pieces are (vertices, normals, offsets,
    facing, source) with facing None for a convex piece, "sphere" for a grown sphere (source: its
    grown vertices) or (normal, point) of the triangle it grew from, and source the vertices
    before growing: a triangle facing away from the pulley is
    skipped (its shadow lies in those of the faces towards P), and so is a piece in the shadow of
    a bigger one (`mss.shadow_culling`). Returns (arrays or None, blocked, nearest clearance [m]).
    """
    pieces, pulley, reach, box_min, box_max = task
    box = box_solid(box_min, box_max)
    shadows, nearest = [], math.inf
    hidden = occluded([piece[4] for piece in pieces], np.array([piece[3] is None for piece in pieces]), pulley)
    for (vertices, normals, offsets, facing, _), skip in zip(pieces, hidden):
        if skip or (isinstance(facing, tuple) and float(np.dot(facing[0], pulley - facing[1])) < 0):
            continue
        points = shadow_points(vertices, normals, offsets, pulley, reach)
        if points is None:
            return None, True, 0.0
        nearest = min(nearest, pulley_clearance(normals, offsets, pulley))
        shadows.append(hull(points) ^ box)
    return _arrays_or_none(union_solids(shadows)), False, nearest


def solids_union(task) -> tuple | None:
    """Union of hulls of point sets and of closed meshes, clipped to the box: a worker's job.

    task: (point sets, meshes as (vertices, faces), box_min, box_max).
    """
    point_sets, meshes, box_min, box_max = task
    box = box_solid(box_min, box_max)
    solids = [hull(points) ^ box for points in point_sets] + [to_manifold(v, f) ^ box for v, f in meshes]
    return _arrays_or_none(union_solids(solids))


def _arrays_or_none(solid: m3d.Manifold):
    if solid.status() != m3d.Error.NoError:
        raise SolidError(f"union of the collision sets failed ({solid.status()})")
    return None if solid.is_empty() else manifold_arrays(solid)



def _run(function, tasks: list, workers: int) -> list:
    """`function` over `tasks`, in up to `workers` forked processes (1: in this process)."""
    if workers <= 1 or len(tasks) <= 1:
        return [function(task) for task in tasks]
    context = multiprocessing.get_context("fork")
    with ProcessPoolExecutor(max_workers=min(workers, len(tasks)), mp_context=context) as pool:
        return list(pool.map(function, tasks))


# --- the map ----------------------------------------------------------------------------------


def exact_collision_map(scene, tolerance: float = GROWTH_TOLERANCE, workers: int | None = None) -> ExactCollisionMap:
    """W_c of `scene` for its fixed pulleys as an exact closed mesh clipped to the workspace box.

    tolerance: [m] how far the polytopes standing for balls and circles may exceed them.
    workers: processes for the per-cable unions (forked; numpy and manifold3d only). None: one
        per core (at most one per cable and the platform) once there are PARALLEL_FROM pieces,
        else 1. The result does not depend on it.
    """
    watch = Stopwatch()
    lap, timings = watch.lap, watch.timings

    mss, workspace = scene.mss, scene.workspace
    box_min, box_max = np.asarray(workspace.min, float), np.asarray(workspace.max, float)
    corners = np.array([[x, y, z] for x in (box_min[0], box_max[0]) for y in (box_min[1], box_max[1]) for z in (box_min[2], box_max[2])])

    cable_ball, cable_excess = containing_ball(mss.cable_radius, tolerance)
    platform_ball, platform_excess = containing_ball(mss.platform_radius, tolerance)
    excess = {"cable": cable_excess, "platform": platform_excess}
    rod = None
    if has_coupling_rod(mss):
        polygon, rod_excess = containing_polygon(mss.coupling_diameter / 2, tolerance)
        rod = np.vstack([np.column_stack([polygon, np.full(len(polygon), z)]) for z in (0.0, mss.coupling_offset)])
        excess["rod"] = rod_excess

    obstacles = [obstacle_pieces(obstacle, tolerance) for obstacle in scene.obstacles]
    lap("decomposition")
    counts = {o.name: len(o.convex) for o in obstacles}
    counts["per_triangle"] = int(sum(len(o.triangles) for o in obstacles))

    # Each piece grown by the cable ball (shadows) and the platform ball and rod (solids at D).
    cable_pieces, platform_points, platform_meshes = [], [], []
    for o in obstacles:
        if o.excess:
            excess[f"obstacle:{o.name}"] = o.excess
        if o.sphere_radius is not None:
            ball, ball_excess = containing_ball(o.sphere_radius + mss.cable_radius, tolerance)
            cable_pieces.append((*grown_hull(o.centre + ball), "sphere", o.centre + ball))  # may be hidden, hides nothing
            ball, platform_ball_excess = containing_ball(o.sphere_radius + mss.platform_radius, tolerance)
            platform_points.append(o.centre + ball)
            excess[f"obstacle:{o.name}"] = max(ball_excess, platform_ball_excess)
            if rod is not None:
                sphere, sphere_excess = containing_ball(o.sphere_radius, tolerance)
                platform_points.append(minkowski_points(o.centre + sphere, rod))
                excess[f"obstacle:{o.name}"] = max(excess[f"obstacle:{o.name}"], sphere_excess)
            continue
        for vertices in o.convex:
            cable_pieces.append((*grown_hull(minkowski_points(vertices, cable_ball)), None, vertices))
            platform_points.append(minkowski_points(vertices, platform_ball))
            if rod is not None:
                platform_points.append(minkowski_points(vertices, rod))
        normals = np.cross(o.triangles[:, 1] - o.triangles[:, 0], o.triangles[:, 2] - o.triangles[:, 0])
        for triangle, normal in zip(o.triangles, normals):
            cable_pieces.append((*grown_hull(minkowski_points(triangle, cable_ball)), (normal, triangle[0]), triangle))
            platform_points.append(minkowski_points(triangle, platform_ball))
            if rod is not None:
                platform_points.append(minkowski_points(triangle, rod))
        platform_meshes.extend(o.leftovers)
    lap("growing")

    if workers is None:
        workers = (os.cpu_count() or 1) if len(cable_pieces) >= PARALLEL_FROM else 1
    pulleys = mss.pulley_positions
    reaches = [float(np.linalg.norm(corners - pulley, axis=1).max()) for pulley in pulleys]
    cable_tasks = [(cable_pieces, pulley, reach, box_min, box_max) for pulley, reach in zip(pulleys, reaches)]
    platform_task = (platform_points, platform_meshes, box_min, box_max)
    results = _run(_part_union, [("cable", task) for task in cable_tasks] + [("solids", platform_task)], workers)
    lap("unions")

    blocked = tuple(i for i, (_, is_blocked, _) in enumerate(results[:-1]) if is_blocked)
    obstacle_excess = max([value for key, value in excess.items() if key.startswith("obstacle:")], default=0.0)
    d_space_bound = {
        i: (cable_excess + obstacle_excess) * reaches[i] / nearest if math.isfinite(nearest) and nearest > 0 else 0.0
        for i, (_, _, nearest) in enumerate(results[:-1])
    }
    box = box_solid(box_min, box_max)
    if blocked:
        result = box
    else:
        parts = [to_manifold(*arrays) for arrays, _, _ in results[:-1] if arrays is not None]
        if results[-1] is not None:
            parts.append(to_manifold(*results[-1]))
        result = union_solids(parts) ^ box
    if result.status() != m3d.Error.NoError:
        raise SolidError(f"union of the collision sets failed ({result.status()})")
    mesh = output_mesh(result)
    lap("final union")
    return ExactCollisionMap(
        mesh=mesh,
        volume=float(mesh.volume) if len(mesh.faces) else 0.0,
        excess=excess,
        d_space_bound=d_space_bound,
        pulley_blocked=blocked,
        pieces=counts,
        timings=timings,
    )


def output_mesh(solid: m3d.Manifold) -> trimesh.Trimesh:
    """The final solid as a mesh that stays closed when written as (float32) STL and read back.

    manifold3d's booleans leave sliver triangles whose corners coincide once rounded to float32,
    which an STL reader merges into non-manifold edges. So: simplify to OUTPUT_TOLERANCE (1 um;
    it also merges coplanar faces, about 5x fewer triangles), round the vertices to float32,
    weld equal ones and drop the faces that collapse. The volume changes by ~1e-8 relative.
    Where the solid touches itself along an edge (two shadows meeting edge to edge: four faces
    on one edge once the duplicated vertices are welded) or rounding flips a sliver, a small box
    (BRIDGE half-size) is added around each such edge and the rest repeated; the map only grows,
    by at most OUTPUT_GROWTH (both variants' bad edges are bridged each round).
    """
    if solid.is_empty():
        return trimesh.Trimesh()
    solid = to_manifold(*manifold_arrays(solid))  # from its arrays: what follows depends on the geometry only
    cube = np.array([[x, y, z] for x in (-BRIDGE, BRIDGE) for y in (-BRIDGE, BRIDGE) for z in (-BRIDGE, BRIDGE)])
    for _ in range(MAX_BRIDGE_ROUNDS):
        bad = []  # the bad edges of both variants, as (2, 3) end points
        for simplified in (solid.set_tolerance(OUTPUT_TOLERANCE), solid):
            mesh = _float32_mesh(simplified)
            if mesh.is_watertight and mesh.is_winding_consistent:
                return mesh
            bad.extend(mesh.vertices[_non_manifold_edges(mesh)])
        if not bad:
            break
        solid = union_solids([solid] + [hull(minkowski_points(ends, cube)) for ends in bad])
    raise SolidError("the collision map does not stay closed at float32 precision")


def _float32_mesh(solid: m3d.Manifold) -> trimesh.Trimesh:
    vertices, faces = manifold_arrays(solid)
    mesh = trimesh.Trimesh(vertices.astype(np.float32).astype(np.float64), faces, process=True)
    faces = mesh.faces
    collapsed = (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 0] == faces[:, 2])
    mesh.update_faces(~collapsed)
    mesh.remove_unreferenced_vertices()
    return mesh


def _non_manifold_edges(mesh: trimesh.Trimesh) -> np.ndarray:
    """(k, 2) vertex indices of the edges that do not have exactly two faces running along them in
    opposite directions (what an STL reader would see as open, non-manifold or flipped)."""
    directed = mesh.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    direction = np.where(directed[:, 0] < directed[:, 1], 1, -1)
    edges, inverse, counts = np.unique(np.sort(directed, axis=1), axis=0, return_inverse=True, return_counts=True)
    balance = np.bincount(inverse.ravel(), weights=direction, minlength=len(edges))
    return edges[(counts != 2) | (balance != 0)]


def _part_union(job):
    kind, task = job
    return cable_union(task) if kind == "cable" else solids_union(task)
