"""An oracle for auditing the STL maps, independent of `mss`: it reads the scene file itself.

Why a second reference beside `mss`'s own (`mss.collision.reference`, `mss.tension`'s cvxpy LP):
those share the scene loading, the shapes' FCL geometry, mesh containment and the cable directions
with the fast paths, so a fault there (a scale, a pose, a mesh's winding) would pass them both.
This one reads the YAML with PyYAML and the meshes with trimesh, builds the lab-frame FCL objects
with scipy's rotations, and solves its own tension LP with scipy's HiGHS; the one thing it takes
from the project is the model of DESIGN.md:

- collision: a flat-ended cylinder of the cable radius from D to each pulley, the platform sphere
  at D, the coupling rod (a cylinder from D down to E, when `coupling_diameter` is given) touch an
  obstacle (FCL), or D lies inside a mesh obstacle (trimesh `contains`: FCL meshes are surfaces);
- force: a tension distribution f_min <= f_i <= f_max with sum f_i u_i = (0, 0, f_z) at both ends
  of the f_z range (the margin t of `f_min + t <= f_i <= f_max - t`, feasible where t >= 0);
- cable lengths within `cable_length_limits`.

Data form: points (N, 3) [m], lab frame B; results (N,) arrays.
"""

from dataclasses import dataclass
from pathlib import Path

import fcl
import numpy as np
import scipy.sparse as sp
import trimesh
import yaml
from scipy.optimize import linprog
from scipy.spatial.transform import Rotation

MARGIN_TOLERANCE = 1e-9  # [N] as DESIGN.md: a margin this far below 0 still counts as feasible
LP_POINTS = 200  # points per block-diagonal HiGHS LP


@dataclass
class Obstacle:
    name: str
    geometry: object  # fcl geometry in the body frame
    transform: np.ndarray  # (4, 4) body -> lab
    mesh: trimesh.Trimesh | None  # lab-frame mesh (mesh obstacles: for containment)
    low: np.ndarray  # lab-frame bounding box [m]
    high: np.ndarray

    def fcl_object(self) -> fcl.CollisionObject:
        return fcl.CollisionObject(self.geometry, fcl.Transform(self.transform[:3, :3], self.transform[:3, 3]))


@dataclass
class AuditScene:
    pulleys: np.ndarray  # (m, 3) [m]
    cable_radius: float
    platform_radius: float
    offset: float  # D = E + (0, 0, offset)
    rod_radius: float | None
    tension_limits: tuple[float, float]
    forces: tuple[float, ...]  # the f_z ends [N]
    length_limits: tuple[float, float] | None
    obstacles: list[Obstacle]
    box_min: np.ndarray
    box_max: np.ndarray


def _pose(pose: dict) -> np.ndarray:
    """Body -> lab transform of a pose {xyz, rpy}: R = Rz(yaw) Ry(pitch) Rx(roll) (extrinsic xyz)."""
    transform = np.eye(4)
    transform[:3, :3] = Rotation.from_euler("xyz", pose.get("rpy", [0, 0, 0])).as_matrix()
    transform[:3, 3] = pose.get("xyz", [0, 0, 0])
    return transform


def _obstacle(entry: dict, folder: Path) -> Obstacle:
    transform = _pose(entry.get("pose", {}))
    if "mesh" in entry:
        body = trimesh.load_mesh(folder / entry["mesh"])
        body.apply_scale(float(entry.get("scale", 1.0)))
        if body.volume < 0:
            body.invert()
        bvh = fcl.BVHModel()
        bvh.beginModel(len(body.vertices), len(body.faces))
        bvh.addSubModel(np.asarray(body.vertices, float), np.asarray(body.faces, np.int32))
        bvh.endModel()
        geometry, local = bvh, body
    elif "box" in entry:
        geometry, local = fcl.Box(*entry["box"]), trimesh.creation.box(entry["box"])
    elif "cylinder" in entry:
        radius, length = entry["cylinder"]["radius"], entry["cylinder"]["length"]
        geometry, local = fcl.Cylinder(radius, length), trimesh.creation.cylinder(radius, length, sections=256)
    else:
        radius = entry["sphere"]["radius"]
        geometry, local = fcl.Sphere(radius), trimesh.creation.icosphere(5, radius)
    lab = local.copy().apply_transform(transform)
    # primitives' tessellations lie inside them: grow their bounding box by 1% for the prefilter
    low, high = lab.bounds
    pad = 0.01 * (high - low) + 1e-6
    return Obstacle(entry["name"], geometry, transform, lab if "mesh" in entry else None, low - pad, high + pad)


def load(scene_path) -> AuditScene:
    """The scene file at `scene_path`, read without `mss`."""
    scene_path = Path(scene_path)
    data = yaml.safe_load(scene_path.read_text())
    mss, workspace = data["mss"], data["workspace"]
    force = mss["suspension_force"]
    forces = tuple(sorted({float(f) for f in (force if isinstance(force, list) else [force])}))
    rod = mss.get("coupling_diameter")
    offset = float(mss["coupling_offset"])
    return AuditScene(
        pulleys=np.array([p["position"] for p in mss["pulleys"]], float),
        cable_radius=mss["cable_diameter"] / 2, platform_radius=mss["platform_diameter"] / 2, offset=offset,
        rod_radius=rod / 2 if rod is not None and offset > 0 else None,
        tension_limits=tuple(map(float, mss["tension_limits"])), forces=forces,
        length_limits=tuple(mss["cable_length_limits"]) if mss.get("cable_length_limits") else None,
        obstacles=[_obstacle(entry, scene_path.parent) for entry in data.get("obstacles") or []],
        box_min=np.array(workspace["min"], float), box_max=np.array(workspace["max"], float),
    )


def _axis_frames(directions: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations whose third column is each unit direction (N, 3) (FCL cylinders lie along z)."""
    helper = np.where(np.abs(directions[:, [0]]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
    first = np.cross(helper, directions)
    first /= np.linalg.norm(first, axis=1, keepdims=True)
    second = np.cross(directions, first)
    return np.stack([first, second, directions], axis=2)


def _segments(scene: AuditScene, points: np.ndarray):
    """Each segment part for D at `points`: (radius, start (N, 3), end (N, 3))."""
    parts = [(scene.cable_radius, points, np.broadcast_to(p, points.shape)) for p in scene.pulleys]
    if scene.rod_radius is not None:
        parts.append((scene.rod_radius, points, points - [0.0, 0.0, scene.offset]))
    return parts


def _part_objects(scene: AuditScene, points: np.ndarray):
    """Per part: a function k -> its FCL object for D at points[k], and its bounding boxes (N, 3) x 2."""
    parts = []
    for radius, start, end in _segments(scene, points):
        axis = end - start
        length = np.maximum(np.linalg.norm(axis, axis=1), 1e-9)
        frames = _axis_frames(axis / length[:, None])
        centres = (start + end) / 2
        make = lambda k, r=radius, f=frames, c=centres, n=length: fcl.CollisionObject(  # noqa: E731
            fcl.Cylinder(r, n[k]), fcl.Transform(f[k], c[k]))
        parts.append((make, np.minimum(start, end) - radius, np.maximum(start, end) + radius))
    sphere = lambda k: fcl.CollisionObject(fcl.Sphere(scene.platform_radius), fcl.Transform(points[k]))  # noqa: E731
    parts.append((sphere, points - scene.platform_radius, points + scene.platform_radius))
    return parts


def collides(scene: AuditScene, points) -> np.ndarray:
    """(N,) bool: some part of the MSS touches an obstacle, or D lies inside a mesh obstacle."""
    points = np.asarray(points, float).reshape(-1, 3)
    hit = np.zeros(len(points), bool)
    for obstacle in scene.obstacles:
        if obstacle.mesh is not None:
            hit |= obstacle.mesh.contains(points)
    objects = [o.fcl_object() for o in scene.obstacles]
    for make, low, high in _part_objects(scene, points):
        for obstacle, target in zip(scene.obstacles, objects):
            near = ~hit & (low <= obstacle.high).all(axis=1) & (high >= obstacle.low).all(axis=1)
            for k in np.flatnonzero(near):
                if fcl.collide(make(k), target, fcl.CollisionRequest(), fcl.CollisionResult()) > 0:
                    hit[k] = True
    return hit


def clearance(scene: AuditScene, points) -> np.ndarray:
    """(N,) [m]: the FCL distance from the MSS to the nearest obstacle (0 where it collides), a lower
    bound on how far D is from the collision set (the distance is 1-Lipschitz in D)."""
    points = np.asarray(points, float).reshape(-1, 3)
    colliding = collides(scene, points)
    distance = np.full(len(points), np.inf)
    objects = [o.fcl_object() for o in scene.obstacles]
    for make, _, _ in _part_objects(scene, points):
        for target in objects:
            for k in np.flatnonzero(~colliding):
                d = fcl.distance(make(k), target, fcl.DistanceRequest(), fcl.DistanceResult())
                distance[k] = min(distance[k], max(d, 0.0))
    distance[colliding] = 0.0
    return distance


def cable_directions(scene: AuditScene, points) -> tuple[np.ndarray, np.ndarray]:
    """Unit directions (N, m, 3) from D towards each pulley and the lengths (N, m) [m]."""
    towards = scene.pulleys[None, :, :] - np.asarray(points, float).reshape(-1, 1, 3)
    lengths = np.linalg.norm(towards, axis=2)
    return towards / lengths[..., None], lengths


def _margins_lp(u: np.ndarray, f_min: float, f_max: float, f_z: float) -> np.ndarray:
    """Max t of `A f = (0, 0, f_z), f_min + t <= f_i <= f_max - t` per point: block-diagonal LPs."""
    n, m = u.shape[:2]
    width = m + 1  # f_1..f_m, t
    k, j, i = np.meshgrid(np.arange(n), np.arange(3), np.arange(m), indexing="ij")  # point, row, cable
    a_eq = sp.csr_array((u[k, i, j].ravel(), ((3 * k + j).ravel(), (k * width + i).ravel())), shape=(3 * n, n * width))
    rows = np.arange(2 * m * n)
    block = rows // (2 * m)
    cable = rows % m
    sign = np.where(rows % (2 * m) < m, -1.0, 1.0)  # -f_i + t <= -f_min, then f_i + t <= f_max
    a_ub = sp.csr_array((np.concatenate([sign, np.ones(len(rows))]),
                         (np.concatenate([rows, rows]), np.concatenate([block * width + cable, block * width + m]))),
                        shape=(len(rows), n * width))
    b_ub = np.where(sign < 0, -f_min, f_max)
    cost = np.zeros(n * width)
    cost[m::width] = -1.0
    b_eq = np.tile([0.0, 0.0, f_z], n)
    solution = linprog(cost, A_ub=a_ub, b_ub=b_ub, A_eq=a_eq, b_eq=b_eq, bounds=(None, None), method="highs")
    if solution.status == 0:
        return solution.x[m::width]
    if n == 1:
        return np.array([-np.inf])  # no distribution at all (A f = b unsolvable)
    return np.concatenate([_margins_lp(u[k : k + 1], f_min, f_max, f_z) for k in range(n)])


def tension_margin(scene: AuditScene, points) -> np.ndarray:
    """(N,) [N]: the smaller tension margin of the two ends of the f_z range."""
    u, _ = cable_directions(scene, points)
    margin = np.full(len(u), np.inf)
    for start in range(0, len(u), LP_POINTS):
        block = slice(start, start + LP_POINTS)
        for f_z in scene.forces:
            margin[block] = np.minimum(margin[block], _margins_lp(u[block], *scene.tension_limits, f_z))
    return margin


def reachable(scene: AuditScene, points) -> np.ndarray:
    if scene.length_limits is None:
        return np.ones(len(np.asarray(points).reshape(-1, 3)), bool)
    _, lengths = cable_directions(scene, points)
    low, high = scene.length_limits
    return ((lengths >= low) & (lengths <= high)).all(axis=1)


def classify(scene: AuditScene, points) -> dict:
    """Non-feasible masks (N,) by volume key, and the margins (N,) [N]."""
    collision = collides(scene, points)
    margin = tension_margin(scene, points)
    force = ~(margin >= -MARGIN_TOLERANCE)
    return {"collision_infeasible": collision, "force_infeasible": force,
            "infeasible": collision | force | ~reachable(scene, points), "margin": margin}
