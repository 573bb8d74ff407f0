import pickle

import numpy as np
import pytest

from mss.evaluate import Evaluator
from mss.grid import workspace_grid
from mss.scene import Workspace, load_scene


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
    grid = workspace_grid(workspace)
    first = grid.points
    assert grid.points is first and not first.flags.writeable
    with pytest.raises(ValueError):
        first[0, 0] = 1.0
    mesh = np.meshgrid(*workspace_grid(workspace).axes, indexing="ij")
    np.testing.assert_array_equal(first, np.stack([m.ravel() for m in mesh], axis=1))
    restored = pickle.loads(pickle.dumps(grid))  # a worker's result carries the grid, not its points
    assert len(pickle.dumps(grid)) < first.nbytes / 10
    np.testing.assert_array_equal(restored.points, first)


def test_an_evaluator_keeps_the_grid_so_every_layout_shares_its_points(module_scene_file):
    scene = load_scene(module_scene_file)
    evaluator = Evaluator()
    maps = evaluator.evaluate(scene)
    moved = evaluator.evaluate(scene.with_obstacle_pose("block", (2.0, 2.0, 0.0), (0.0, 0.0, 0.0)))
    assert moved.points is maps.points and moved.grid is maps.grid
