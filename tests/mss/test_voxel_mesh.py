"""The voxel surface (mss.voxel_mesh) on random cell sets: its exposed faces and surface
vertices agree with a literal reference (np.diff along each axis, the corners of every exposed
face), and the filled set meshes to a closed surface of exactly its cells' volume."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from mss.voxel_mesh import _exposed_faces, _surface_vertices, cells_mesh, fill_non_manifold


def random_solid(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    shape = tuple(rng.integers(1, 9, 3))
    return rng.random(shape) < rng.uniform(0.1, 0.9)


def reference_faces(padded: np.ndarray) -> dict:
    """(axis, sign) -> set of lowest-corner coordinates, from np.diff (+1: entering the solid)."""
    faces = {}
    for axis in range(3):
        change = np.diff(padded.astype(np.int8), axis=axis)
        for sign in (1, -1):
            corner = np.argwhere(change == sign)
            corner[:, axis] += 1
            faces[axis, sign] = set(map(tuple, corner))
    return faces


@settings(max_examples=80, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_exposed_faces_and_surface_vertices_match_the_reference(seed):
    padded = np.pad(random_solid(seed), 1)
    found = _exposed_faces(padded)
    expected = reference_faces(padded)
    assert {(axis, sign): set(map(tuple, corner)) for axis, _, _, sign, corner in found} == expected
    corners = set()
    for axis, u, v, _, corner in found:
        for du in (0, 1):
            for dv in (0, 1):
                corners |= set(map(tuple, corner + np.eye(3, dtype=int)[u] * du + np.eye(3, dtype=int)[v] * dv))
    assert set(map(tuple, _surface_vertices(padded))) == corners


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_filled_cells_mesh_to_a_closed_surface_of_their_volume(seed):
    kept = random_solid(seed)
    solid = kept.copy()
    added = fill_non_manifold(solid)
    assert (solid >= kept).all() and solid.sum() == kept.sum() + len(added)
    if not solid.any():
        return
    size = np.array([0.1, 0.2, 0.3])
    mesh = cells_mesh(solid, np.zeros(3), size)
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert abs(mesh.volume - solid.sum() * size.prod()) < 1e-9
    assert mesh.contains((np.argwhere(kept) + 0.5) * size).all()
