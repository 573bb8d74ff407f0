"""Obstacle shapes: what each kind of obstacle is, for every module that needs to know.

Data form: a shape lives in its obstacle's body frame [m]; points are columns (3, K) for the fast
path's signed distances and rows (N, 3) elsewhere. Each shape gives

- `local_mesh()`: its closed surface (primitives tessellated, for display, maps and FCL-free uses);
- `fcl_geometry()`: its python-fcl geometry (primitives solid, a mesh a BVH surface);
- `centre`, `half`: the body-frame box that bounds it (the fast path's culling);
- `inside_surface(points)`: points that FCL's model does not report although they are in the
  solid (inside a surface-only mesh; never for a solid primitive);
- `convex_pieces(tolerance)`: convex body-frame pieces whose union contains it (the exact map);
- `file_geometry()`: how robot-tool files (URDF, MoveIt scenes) name it: a tag (box, cylinder,
  sphere, mesh) and its sizes [m] in those formats' order, or a mesh's file and scale;
- for a `Primitive`, the fast path's analytic description: a convex `signed_distance`, the half
  extents of a box inside it (`inscribed_half`, or None), and optionally a closed form for the
  distance to a segment (`segment_distance`) or for the closest point along one
  (`closest_parameter`); without them the fast path brackets the minimum by golden section.

`shape_of(obstacle)` is the one place that maps a scene obstacle to its shape: the obstacle's
file key names the class in `SHAPES`, and an obstacle with no known key is an error there.
Adding a primitive: a `Primitive` subclass here with its entry in `SHAPES`, and its field in
`mss.scene.Obstacle`.
"""

import math
from pathlib import Path
from typing import ClassVar, NamedTuple

import fcl
import numpy as np
import trimesh

from .geometry import dot_columns, norm_columns, segment_box_interval
from .meshes import MeshBody


class ShapePieces(NamedTuple):
    """A shape as convex pieces in its body frame [m].

    convex: vertex arrays (k, 3), each the vertices of one convex piece.
    leftovers: closed meshes (vertices, faces) that cutting left non-convex (taken per triangle).
    excess: [m] how far the pieces may exceed the true shape.
    sphere_radius: [m] for a sphere (grown as one ball about the body origin), else None.
    """

    convex: list
    leftovers: list
    excess: float = 0.0
    sphere_radius: float | None = None


class Shape:
    """The base of every obstacle shape (see the module docstring for what each one gives)."""

    key: ClassVar[str]  # the obstacle's file key
    centre: np.ndarray  # (3,) [m] centre of the bounding box, body frame
    half: np.ndarray  # (3,) [m] half extents of the bounding box

    def local_mesh(self) -> trimesh.Trimesh:
        raise NotImplementedError

    def fcl_geometry(self):
        raise NotImplementedError

    def inside_surface(self, points: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def convex_pieces(self, tolerance: float) -> ShapePieces:
        raise NotImplementedError

    def file_geometry(self) -> tuple[str, dict]:
        """(tag, attributes) as URDF writes it; a primitive's attribute values are sizes [m]."""
        raise NotImplementedError


class Primitive(Shape):
    """A convex solid centred on its body origin, with a closed-form signed distance."""

    inscribed_half: np.ndarray | None  # half extents of a box inside the solid, or None
    segment_distance = None  # optional: (start, axis) columns -> (K,) distance [m] of each segment, 0 if it meets
    closest_parameter = None  # optional: (start, axis, length) -> (K,) s in [0, 1] closest to the solid

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distance [m] of body-frame columns (3, K), negative inside; convex."""
        raise NotImplementedError

    def inside_surface(self, points: np.ndarray) -> np.ndarray:
        return np.zeros(len(points), dtype=bool)  # FCL knows primitives as solids


class Box(Primitive):
    key = "box"

    def __init__(self, extents):
        self.extents = tuple(float(e) for e in extents)
        self.half = np.array(extents, dtype=float) / 2
        self.centre = np.zeros(3)
        self.inscribed_half = self.half
        self._edges = _box_edges(self.half)

    def local_mesh(self):
        return trimesh.creation.box(extents=self.extents)

    def fcl_geometry(self):
        return fcl.Box(*self.extents)

    def signed_distance(self, points):
        excess = np.abs(points) - self.half[:, None]
        outside = norm_columns(np.maximum(excess, 0.0))
        return outside + np.minimum(np.maximum(np.maximum(excess[0], excess[1]), excess[2]), 0.0)

    def segment_distance(self, start, axis):
        """Distance [m] from each segment start -> start + axis (columns (3, K)) to the solid box:
        0 where the segment meets it, else the smallest of its ends' distances and its distances
        to the 12 edges (a closest point of the box to a segment that misses it lies on an edge,
        unless an end's closest point does as well)."""
        s0, s1 = segment_box_interval(start, axis, self.half)
        ends = np.minimum(self.signed_distance(start), self.signed_distance(start + axis))
        q, e = self._edges
        p, d = start[:, None, :], axis[:, None, :]  # (3, 1, K) against edges (3, 12, 1)
        r = p - q
        a = dot_columns(d, d)  # (1, K)
        e2 = dot_columns(e, e)  # (12, 1)
        f = dot_columns(e, r)
        c = dot_columns(d, r)
        b = dot_columns(d, e)
        denominator = a * e2 - b * b
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.where(denominator > 1e-300, np.clip((b * f - c * e2) / denominator, 0.0, 1.0), 0.0)
            t = (b * s + f) / e2
            s = np.where(t < 0, np.clip(-c / a, 0.0, 1.0), np.where(t > 1, np.clip((b - c) / a, 0.0, 1.0), s))
            s = np.where(a > 0, s, 0.0)
        t = np.clip((b * s + f) / e2, 0.0, 1.0)
        gap = r + s * d - t * e
        edges = np.sqrt(dot_columns(gap, gap)).min(axis=0)
        return np.where(s0 <= s1, 0.0, np.minimum(np.maximum(ends, 0.0), edges))

    def file_geometry(self):
        return "box", {"size": self.extents}

    def convex_pieces(self, tolerance):
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float) * self.half
        return ShapePieces([corners], [])


def _box_edges(half):
    """The 12 edges of the box |x| <= half as (start (3, 12, 1), vector (3, 12, 1))."""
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


class Cylinder(Primitive):
    """A cylinder along its body z axis."""

    key = "cylinder"
    MESH_SECTIONS = 64

    def __init__(self, radius: float, length: float):
        self.radius, self.length = float(radius), float(length)
        self.half_length = self.length / 2
        self.half = np.array([self.radius, self.radius, self.half_length])
        self.centre = np.zeros(3)
        self.inscribed_half = np.array([self.radius / math.sqrt(2.0), self.radius / math.sqrt(2.0), self.half_length])

    def local_mesh(self):
        return trimesh.creation.cylinder(radius=self.radius, height=self.length, sections=self.MESH_SECTIONS)

    def fcl_geometry(self):
        return fcl.Cylinder(self.radius, self.length)

    def signed_distance(self, points):
        radial = np.hypot(points[0], points[1]) - self.radius
        axial = np.abs(points[2]) - self.half_length
        outside = np.hypot(np.maximum(radial, 0.0), np.maximum(axial, 0.0))
        return outside + np.minimum(np.maximum(radial, axial), 0.0)

    def file_geometry(self):
        return "cylinder", {"radius": self.radius, "length": self.length}

    def convex_pieces(self, tolerance):
        from .solids import containing_polygon

        polygon, excess = containing_polygon(self.radius, tolerance)
        prism = np.vstack([np.column_stack([polygon, np.full(len(polygon), z)]) for z in (-self.half_length, self.half_length)])
        return ShapePieces([prism], [], excess)


class Sphere(Primitive):
    key = "sphere"
    MESH_SUBDIVISIONS = 3

    def __init__(self, radius: float):
        self.radius = float(radius)
        self.half = np.full(3, self.radius)
        self.centre = np.zeros(3)
        self.inscribed_half = None

    def local_mesh(self):
        return trimesh.creation.icosphere(subdivisions=self.MESH_SUBDIVISIONS, radius=self.radius)

    def fcl_geometry(self):
        return fcl.Sphere(self.radius)

    def signed_distance(self, points):
        return norm_columns(points) - self.radius

    def closest_parameter(self, start, axis, length):
        """The centre projected on each segment, as s in [0, 1]."""
        return np.clip(-dot_columns(start, axis) / np.maximum(length**2, 1e-300), 0.0, 1.0)

    def file_geometry(self):
        return "sphere", {"radius": self.radius}

    def convex_pieces(self, tolerance):
        return ShapePieces([], [], 0.0, self.radius)


class MeshShape(Shape):
    """A closed triangle mesh from a file; FCL knows it as a surface only."""

    key = "mesh"

    def __init__(self, body: MeshBody, source: Path, scale: float = 1.0):
        self.source, self.scale = Path(source), float(scale)
        self.body = body
        self.mesh = body.mesh
        self.structures = body.structures
        low, high = (np.asarray(bound, dtype=float) for bound in self.mesh.bounds)
        self.centre = (low + high) / 2
        self.half = (high - low) / 2

    def local_mesh(self):
        return self.mesh

    def file_geometry(self):
        return "mesh", {"filename": self.source, "scale": (self.scale,) * 3}

    def fcl_geometry(self):
        """The FCL surface model (BVH), built once per mesh."""
        return self.structures.get("bvh", self._bvh)

    def _bvh(self):
        bvh = fcl.BVHModel()
        bvh.beginModel(len(self.mesh.vertices), len(self.mesh.faces))
        bvh.addSubModel(np.asarray(self.mesh.vertices, dtype=float), np.asarray(self.mesh.faces, dtype=np.int32))
        bvh.endModel()
        return bvh

    def inside_surface(self, points):
        return self.contains(points)

    def contains(self, points: np.ndarray) -> np.ndarray:
        """(N,) bool: body-frame `points` (N, 3) inside the closed mesh (trimesh `contains`, embree).

        The fast path and the reference both call this, so they agree on it; it is undefined
        within about 1e-6 m of the surface, where the platform sphere touches the surface anyway.
        (trimesh re-casts the rare point whose two parity rays disagree in a random direction, so
        such a point could in principle differ between two calls.)
        """
        if len(points) == 0:
            return np.zeros(0, dtype=bool)
        return np.asarray(self.mesh.contains(points), dtype=bool)

    def convex_pieces(self, tolerance):
        """Cut exactly by planes through reflex edges, once per mesh (`mss.convex_decomposition`)."""
        return self.structures.get("convex_pieces", self._decompose)

    def _decompose(self) -> ShapePieces:
        from .convex_decomposition import convex_pieces
        from .solids import manifold_arrays, to_manifold

        convex, leftovers, excess = convex_pieces(to_manifold(self.mesh.vertices, self.mesh.faces))
        return ShapePieces(convex, [manifold_arrays(piece) for piece in leftovers], excess)


SHAPES = {  # file key -> the shape of an obstacle that gives it (scene order of the keys)
    "mesh": lambda obstacle: MeshShape(obstacle.mesh_body, obstacle.mesh, obstacle.scale or 1.0),
    "box": lambda obstacle: Box(obstacle.box),
    "cylinder": lambda obstacle: Cylinder(obstacle.cylinder.radius, obstacle.cylinder.length),
    "sphere": lambda obstacle: Sphere(obstacle.sphere.radius),
}


def shape_kind(obstacle) -> str:
    """The file key that gives `obstacle` its shape; ValueError if it gives none."""
    for key in SHAPES:
        if getattr(obstacle, key, None) is not None:
            return key
    raise ValueError(f"obstacle '{obstacle.name}' has no shape; give one of {', '.join(SHAPES)}")


def shape_of(obstacle) -> Shape:
    """The body-frame shape of a scene obstacle (a mesh's body shared with every copy of it)."""
    return SHAPES[shape_kind(obstacle)](obstacle)
