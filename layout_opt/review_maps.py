"""The maps as the review recording draws them: few triangles, the same surfaces.

A map mesh (`mss.maps.map_mesh`: marching cubes on the grid, two or so triangles per boundary
cell) has large flat stretches; `display_map` merges their triangles without moving the surface
(fast-simplification's lossless mode), about a quarter of the triangles, then thins a mesh that
is still too large for the viewer (`display_mesh`). `feasible_display_points` picks the feasible
grid points shown, a coarser lattice than the grid.
"""

import fast_simplification
import numpy as np
import trimesh

from mss import WorkspaceGrid, map_mesh

MAX_DISPLAY_FACES = 30_000  # per map mesh; beyond this it is thinned for display (finer grids)
FEASIBLE_POINT_STRIDE = (2, 2, 4)  # feasible points shown: every 2nd grid point in x and y, every 4th in z


def display_map(grid: WorkspaceGrid, mask: np.ndarray) -> trimesh.Trimesh:
    """The closed mesh around the grid points where `mask` (N,) is true, as drawn (see above)."""
    return display_mesh(merged_flat(map_mesh(grid, mask), grid.spacing))


def merged_flat(mesh: trimesh.Trimesh, spacing) -> trimesh.Trimesh:
    """`mesh` with the triangles of each flat stretch merged: the same surface (lossless edge
    collapses, done in grid units where a cell is a unit cube), far fewer triangles."""
    if not len(mesh.faces):
        return mesh
    spacing = np.asarray(spacing, float)
    vertices, faces = fast_simplification.simplify(np.asarray(mesh.vertices) / spacing, np.asarray(mesh.faces), lossless=True)
    merged = trimesh.Trimesh(vertices * spacing, faces, process=False)  # merging vertices would pinch touching parts
    # The lossless collapses can open a closed surface (seen on a union of touching balls): then
    # the recording shows the surface unmerged rather than a map with holes.
    return merged if merged.is_watertight or not mesh.is_watertight else mesh


def display_mesh(mesh: trimesh.Trimesh, max_faces: int = MAX_DISPLAY_FACES) -> trimesh.Trimesh:
    """`mesh` with at most `max_faces` faces, by vertex clustering (for display only, not closed)."""
    if len(mesh.faces) <= max_faces:
        return mesh
    vertices, faces = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    cell = 2.0 * float(mesh.edges_unique_length.mean())
    while True:
        keys = np.floor(vertices / cell).astype(np.int64)
        _, cluster, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
        cluster = cluster.ravel()
        merged = np.zeros((len(counts), 3))
        np.add.at(merged, cluster, vertices)
        merged /= counts[:, None]
        new_faces = cluster[faces]
        keep = (new_faces[:, 0] != new_faces[:, 1]) & (new_faces[:, 1] != new_faces[:, 2]) & (new_faces[:, 0] != new_faces[:, 2])
        new_faces = new_faces[keep]
        _, first = np.unique(np.sort(new_faces, axis=1), axis=0, return_index=True)
        new_faces = new_faces[np.sort(first)]
        if len(new_faces) <= max_faces:
            return trimesh.Trimesh(merged, new_faces, process=False)
        cell *= 1.5


def feasible_display_points(grid: WorkspaceGrid, feasible: np.ndarray) -> np.ndarray:
    """(K, 3) float32 [m]: the feasible grid points on the display lattice (`FEASIBLE_POINT_STRIDE`)."""
    on_lattice = np.zeros(grid.shape, bool)
    on_lattice[:: FEASIBLE_POINT_STRIDE[0], :: FEASIBLE_POINT_STRIDE[1], :: FEASIBLE_POINT_STRIDE[2]] = True
    return grid.points[np.asarray(feasible, bool) & on_lattice.ravel()].astype(np.float32)
