"""Non-feasibility maps: closed triangle meshes in the lab frame [m] around sets of grid points.

Marching cubes on the boolean grid padded by one cell (so the surface closes at the workspace
boundary), level 0.5: the surface passes half way between an infeasible point and each feasible
neighbour, so every infeasible grid point lies inside and every feasible one outside. The
classic (Lorensen) case table is used: skimage's default Lewiner tables leave holes on
binary fields with diagonal neighbours (seen on random grids here). The lab's
manipulator collision checker applies the D maps to point D, the E maps (shifted down by the
coupling offset) to the coupling point E.
"""

from pathlib import Path

import manifold3d
import numpy as np
import trimesh
from skimage.measure import marching_cubes

from .conditions import map_sets
from .files import write_atomic
from .grid import WorkspaceGrid

INFLATE_SPHERE_SEGMENTS = 16  # polygon sphere for --inflate, scaled so that it contains the true one


def map_mesh(grid: WorkspaceGrid, mask, inflate: float = 0.0) -> trimesh.Trimesh:
    """Closed, outward-wound mesh around the grid points where `mask` (N,) is true.

    `inflate` [m] grows it by a safety margin (Minkowski sum with a sphere, by manifold3d).
    An empty mask gives an empty mesh.
    """
    volume = np.pad(np.asarray(mask, bool).reshape(grid.shape), 1)
    if not volume.any():
        return trimesh.Trimesh()
    vertices, faces, _, _ = marching_cubes(
        volume.astype(np.float32), level=0.5, spacing=tuple(grid.spacing), gradient_direction="ascent", method="lorensen"
    )
    vertices += grid.box_min - grid.spacing  # index 0 of the padded grid is one step below min
    mesh = trimesh.Trimesh(vertices, faces, process=True)
    if inflate > 0:
        mesh = _inflate(mesh, inflate)
    return mesh


def _inflate(mesh: trimesh.Trimesh, margin: float) -> trimesh.Trimesh:
    solid = manifold3d.Manifold(
        manifold3d.Mesh(vert_properties=np.asarray(mesh.vertices, np.float32), tri_verts=np.asarray(mesh.faces, np.uint32))
    )
    if solid.status() != manifold3d.Error.NoError or solid.is_empty():
        raise RuntimeError(f"map mesh is not a manifold ({solid.status()}); cannot inflate it")
    grown = solid.minkowski_sum(_containing_sphere(margin)).to_mesh()
    return trimesh.Trimesh(np.asarray(grown.vert_properties[:, :3], float), np.asarray(grown.tri_verts), process=True)


def _containing_sphere(radius: float) -> manifold3d.Manifold:
    """A polygon sphere whose faces are all at least `radius` from its centre."""
    unit = manifold3d.Manifold.sphere(1.0, INFLATE_SPHERE_SEGMENTS)
    mesh = unit.to_mesh()
    triangles = np.asarray(mesh.vert_properties[:, :3], float)[np.asarray(mesh.tri_verts)]
    normals = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    inscribed = np.abs(np.einsum("ij,ij->i", normals, triangles[:, 0])).min()
    return manifold3d.Manifold.sphere(radius / inscribed, INFLATE_SPHERE_SEGMENTS)


def map_meshes(maps, inflate: float = 0.0, coupling_offset: float = 0.0) -> dict[str, trimesh.Trimesh]:
    """The maps of a `FeasibilityMaps` (`mss.conditions.map_sets`, six for the bundled conditions):
    `<stem>` for D and `<stem>_E` for E, by file stem."""
    masks = maps.masks()
    meshes = {}
    for stem, key in map_sets().items():
        mesh = map_mesh(maps.grid, masks[key], inflate)
        meshes[stem] = mesh
        meshes[f"{stem}_E"] = mesh.copy().apply_translation([0.0, 0.0, -coupling_offset])
    return meshes


def write_stl(mesh: trimesh.Trimesh, path: Path, header: bytes = b"") -> None:
    """Binary STL, atomically; `header` (at most 80 bytes) goes in the file's 80-byte header."""
    content = trimesh.exchange.stl.export_stl(mesh) if len(mesh.faces) else _empty_stl()
    write_atomic(path, header[:80].ljust(80, b"\0") + content[80:])


def _empty_stl() -> bytes:
    return b"\0" * 80 + (0).to_bytes(4, "little")
