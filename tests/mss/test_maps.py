import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from mss.grid import workspace_grid
from mss.maps import map_mesh, write_stl
from mss.scene import Workspace

GRID = workspace_grid(Workspace(min=(0.0, -1.0, 0.5), max=(1.5, 0.5, 1.2), spacing=(0.25, 0.25, 0.1)))


def _inside(mesh, points):
    return mesh.contains(points)


@settings(max_examples=60, deadline=None)
@given(arrays(bool, GRID.count, elements=st.booleans()))
def test_infeasible_points_inside_feasible_outside(mask):
    mesh = map_mesh(GRID, mask)
    if not mask.any():
        assert len(mesh.faces) == 0
        return
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    inside = _inside(mesh, GRID.points)
    np.testing.assert_array_equal(inside, mask)


def test_full_box_map_reaches_half_a_step_past_the_boundary(tmp_path):
    mesh = map_mesh(GRID, np.ones(GRID.count, bool))
    lo, hi = mesh.bounds
    np.testing.assert_allclose(lo, GRID.box_min - GRID.spacing / 2, atol=1e-9)
    np.testing.assert_allclose(hi, GRID.box_max + GRID.spacing / 2, atol=1e-9)
    write_stl(mesh, tmp_path / "m.stl")
    loaded = trimesh.load_mesh(tmp_path / "m.stl")
    assert loaded.is_watertight and loaded.volume == pytest.approx(mesh.volume, rel=1e-6)
    assert (tmp_path / "m.stl").read_bytes()[:5] != b"solid"  # binary


def test_inflate_grows_by_the_margin():
    mask = np.zeros(GRID.shape, bool)
    mask[2:4, 2:4, 2:5] = True
    plain = map_mesh(GRID, mask.ravel())
    grown = map_mesh(GRID, mask.ravel(), inflate=0.05)
    assert grown.is_watertight and grown.volume > plain.volume
    probes = plain.vertices + 0.0499 * plain.vertex_normals
    assert grown.contains(probes).all()
    np.testing.assert_allclose(grown.bounds, plain.bounds + [[-0.05] * 3, [0.05] * 3], atol=0.005)
