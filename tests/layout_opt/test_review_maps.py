"""The maps as the recording draws them against the full marching-cubes maps (`mss.maps.map_mesh`)."""

import numpy as np
import trimesh
from hypothesis import example, given, settings
from hypothesis import strategies as st

from layout_opt.review_maps import FEASIBLE_POINT_STRIDE, display_map, feasible_display_points, merged_flat
from mss.grid import workspace_grid
from mss.maps import map_mesh
from mss.scene import Workspace


def _grid(rng):
    shape = rng.integers(3, 9, 3)
    spacing = np.array([0.25, 0.25, 0.05]) * rng.uniform(0.5, 2.0)
    low = np.array([0.0, 0.0, 0.5])
    return workspace_grid(Workspace(min=list(low), max=list(low + (shape - 1) * spacing), spacing=list(spacing)))


def _mask(rng, grid) -> np.ndarray:
    """A union of a few boxes and balls of grid points (flat stretches and curved ones)."""
    points, low, high = grid.points, grid.box_min, grid.box_max
    mask = np.zeros(len(points), bool)
    for _ in range(rng.integers(1, 4)):
        centre, size = rng.uniform(low, high), rng.uniform(0.1, 0.6) * (high - low)
        if rng.random() < 0.5:
            mask |= (np.abs(points - centre) <= size).all(axis=1)
        else:
            mask |= (((points - centre) / size) ** 2).sum(axis=1) <= 1.0
    return mask


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1))
@example(737498830)  # the lossless merge opened this surface (CI, 15 Dec 2026)
def test_merging_flat_stretches_keeps_the_surface(seed):
    rng = np.random.default_rng(seed)
    grid = _grid(rng)
    mask = _mask(rng, grid)
    full = map_mesh(grid, mask)
    merged = merged_flat(full, grid.spacing)
    if not len(full.faces):
        assert not len(merged.faces)
        return
    assert merged.is_watertight and len(merged.faces) <= len(full.faces)
    np.testing.assert_allclose(merged.volume, full.volume, rtol=1e-9)
    # the same surface, in grid units (a cell a unit cube): each one's vertices and surface samples on the other
    full_units = trimesh.Trimesh(full.vertices / grid.spacing, full.faces)
    merged_units = trimesh.Trimesh(merged.vertices / grid.spacing, merged.faces)
    samples = trimesh.sample.sample_surface(merged_units, 200, seed=int(seed % 2**31))[0]
    for points, surface in ((full_units.vertices, merged_units), (merged_units.vertices, full_units), (samples, full_units)):
        assert trimesh.proximity.closest_point(surface, points)[1].max() < 1e-6


def test_the_display_map_has_far_fewer_triangles_on_a_flat_block():
    grid = workspace_grid(Workspace(min=[0.0, 0.0, 0.0], max=[2.0, 2.0, 1.0], spacing=[0.25, 0.25, 0.05]))
    block = (np.abs(grid.points - [1.0, 1.0, 0.5]) <= [0.5, 0.5, 0.3]).all(axis=1)
    full, shown = map_mesh(grid, block), display_map(grid, block)
    assert len(shown.faces) * 5 < len(full.faces)  # 576 -> 74: only the chamfered edges and corners are left
    np.testing.assert_allclose(shown.bounds, full.bounds)


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_feasible_display_points_are_the_feasible_ones_on_the_lattice(seed):
    rng = np.random.default_rng(seed)
    grid = _grid(rng)
    feasible = rng.random(grid.count) < 0.5
    i, j, k = np.unravel_index(np.arange(grid.count), grid.shape)
    on_lattice = (i % FEASIBLE_POINT_STRIDE[0] == 0) & (j % FEASIBLE_POINT_STRIDE[1] == 0) & (k % FEASIBLE_POINT_STRIDE[2] == 0)
    np.testing.assert_array_equal(feasible_display_points(grid, feasible), grid.points[feasible & on_lattice].astype(np.float32))
