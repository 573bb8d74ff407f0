"""Solids for the exact collision map: manifold3d <-> arrays, and polytopes that contain balls.

Data form: solids are manifold3d `Manifold`s; meshes cross the boundary as (vertices (n, 3)
float64, faces (k, 3) int) arrays. A ball or circle is replaced by a polytope that contains it
(an icosphere or a regular polygon scaled so that its faces lie outside the curved surface), with
its excess [m] stated, so that every set built from them is conservative by a known bound.
"""

import math

import manifold3d as m3d
import numpy as np
import trimesh

GROWTH_TOLERANCE = 5e-4  # [m] a containing polytope exceeds its ball or circle by at most this
MAX_SPHERE_SUBDIVISIONS = 5  # icosphere subdivisions: 5 has 10,242 vertices


class SolidError(RuntimeError):
    """manifold3d refused a solid (not a manifold): a bug or a broken mesh, not user input."""


# --- manifold3d <-> arrays --------------------------------------------------------------------


def to_manifold(vertices, faces) -> m3d.Manifold:
    """A closed triangle mesh (float64 vertices, outward winding) as a manifold3d solid."""
    solid = m3d.Manifold(
        m3d.Mesh64(vert_properties=np.array(vertices, dtype=np.float64, order="C"), tri_verts=np.array(faces, dtype=np.uint64, order="C"))
    )
    if solid.status() != m3d.Error.NoError or solid.is_empty():
        raise SolidError(f"mesh is not a closed manifold for manifold3d ({solid.status()})")
    return solid


def manifold_arrays(solid: m3d.Manifold) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (n, 3) float64, faces (k, 3) int64) of a solid."""
    mesh = solid.to_mesh64()
    return np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3], np.asarray(mesh.tri_verts, dtype=np.int64)


def manifold_trimesh(solid: m3d.Manifold) -> trimesh.Trimesh:
    vertices, faces = manifold_arrays(solid)
    return trimesh.Trimesh(vertices, faces, process=False)


def hull(points) -> m3d.Manifold:
    return m3d.Manifold.hull_points(np.ascontiguousarray(points, dtype=np.float64))


def box_solid(box_min, box_max) -> m3d.Manifold:
    box_min, box_max = np.asarray(box_min, float), np.asarray(box_max, float)
    return m3d.Manifold.cube(tuple(box_max - box_min)).translate(tuple(box_min))



# --- polytopes that contain balls and circles --------------------------------------------------


def _unit_icosphere(subdivisions: int) -> tuple[np.ndarray, float]:
    """Icosphere vertices scaled so every face is at distance 1 from the centre; circumradius."""
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)
    triangles = sphere.vertices[sphere.faces]
    normals = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    inradius = np.abs(np.einsum("ij,ij->i", normals, triangles[:, 0])).min()
    vertices = sphere.vertices / inradius
    vertices.flags.writeable = False
    return vertices, float(np.linalg.norm(vertices, axis=1).max())


# A table of constants built once at import (about 30 ms), read-only: no cache that fills while
# the program runs.
UNIT_ICOSPHERES = tuple(_unit_icosphere(s) for s in range(1, MAX_SPHERE_SUBDIVISIONS + 1))


def containing_ball(radius: float, tolerance: float = GROWTH_TOLERANCE) -> tuple[np.ndarray, float]:
    """Vertices (k, 3) of a polytope containing the ball of `radius` [m] at 0, and its excess [m].

    The coarsest icosphere (subdivisions 1..MAX_SPHERE_SUBDIVISIONS) whose circumradius exceeds
    `radius` by at most `tolerance`, or the finest one.
    """
    for subdivisions in range(1, MAX_SPHERE_SUBDIVISIONS + 1):
        vertices, circumradius = UNIT_ICOSPHERES[subdivisions - 1]
        if radius * (circumradius - 1.0) <= tolerance:
            break
    return vertices * radius, radius * (circumradius - 1.0)


def containing_polygon(radius: float, tolerance: float = GROWTH_TOLERANCE) -> tuple[np.ndarray, float]:
    """Vertices (k, 2) of a regular polygon containing the circle of `radius` [m], its excess [m]."""
    sections = 8
    while radius * (1.0 / math.cos(math.pi / sections) - 1.0) > tolerance and sections < 4096:
        sections *= 2
    outer = radius / math.cos(math.pi / sections)
    angles = 2.0 * math.pi * np.arange(sections) / sections
    return np.stack([outer * np.cos(angles), outer * np.sin(angles)], axis=1), outer - radius


def minkowski_points(vertices, offsets) -> np.ndarray:
    """All sums (k * q, 3) of `vertices` (k, 3) and `offsets` (q, 3): hull = Minkowski sum."""
    return (np.asarray(vertices, float)[:, None, :] + np.asarray(offsets, float)[None, :, :]).reshape(-1, 3)



# --- unions -----------------------------------------------------------------------------------


def union_solids(solids: list) -> m3d.Manifold:
    """Union of solids as a balanced tree over a space-filling-curve (Morton) order of their centres.

    Neighbours in space are joined first, so each boolean meets few faces; a flat batch union
    of the bundled lab's pieces was about 3 times slower.
    """
    solids = [s for s in solids if s is not None and not s.is_empty()]
    if not solids:
        return m3d.Manifold()
    if len(solids) > 2:
        solids = [solids[k] for k in _morton_order(np.array([_centre(s) for s in solids]))]
    while len(solids) > 1:
        solids = [solids[k] + solids[k + 1] if k + 1 < len(solids) else solids[k] for k in range(0, len(solids), 2)]
        for solid in solids:
            solid.num_tri()  # evaluate now: a deep lazy tree is slower
    return solids[0]


def _morton_order(points: np.ndarray) -> np.ndarray:
    low, high = points.min(axis=0), points.max(axis=0)
    cells = np.floor((points - low) / np.maximum(high - low, 1e-12) * 1023).astype(np.int64)
    code = np.zeros(len(points), dtype=np.int64)
    for bit in range(10):
        for axis in range(3):
            code |= ((cells[:, axis] >> bit) & 1) << (3 * bit + axis)
    return np.argsort(code, kind="stable")


def _centre(solid: m3d.Manifold) -> np.ndarray:
    box = np.asarray(solid.bounding_box(), float)
    return (box[:3] + box[3:]) / 2

