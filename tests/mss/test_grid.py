import numpy as np
import pytest

from mss.grid import workspace_grid
from mss.scene import Workspace


def test_paper_grid_has_24633_points_in_ij_order():
    grid = workspace_grid(Workspace(min=(0.0, 0.0, 0.5), max=(5.5, 5.0, 3.0), spacing=(0.25, 0.25, 0.05)))
    assert grid.shape == (23, 21, 51) and grid.count == 24633
    points = grid.points
    np.testing.assert_allclose(points[0], [0.0, 0.0, 0.5])
    np.testing.assert_allclose(points[-1], [5.5, 5.0, 3.0])
    np.testing.assert_allclose(points[1], [0.0, 0.0, 0.55])  # z fastest, x slowest
    np.testing.assert_allclose(points[51], [0.0, 0.25, 0.5])
    assert grid.box_volume == pytest.approx(68.75)


def test_spacing_that_does_not_divide_stops_inside_and_volume_is_a_fraction():
    grid = workspace_grid(Workspace(min=(0.0, 0.0, 0.0), max=(1.0, 1.0, 1.0), spacing=(0.3, 0.5, 1.0)))
    assert grid.shape == (4, 3, 2)
    np.testing.assert_allclose(grid.axes[0], [0.0, 0.3, 0.6, 0.9])
    mask = np.zeros(grid.count, bool)
    mask[:6] = True
    assert grid.volume(mask) == pytest.approx(0.25)


def test_points_are_built_once_per_grid_and_read_only():
    workspace = Workspace(min=(0.0, 0.0, 0.5), max=(5.5, 5.0, 3.0), spacing=(0.25, 0.25, 0.05))
    first, second = workspace_grid(workspace).points, workspace_grid(workspace).points
    assert first is second and not first.flags.writeable
    with pytest.raises(ValueError):
        first[0, 0] = 1.0
    mesh = np.meshgrid(*workspace_grid(workspace).axes, indexing="ij")
    np.testing.assert_array_equal(first, np.stack([m.ravel() for m in mesh], axis=1))
