"""evaluate(): hand-computed cases, both methods, the bundled scene, and the search cache."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mss.evaluate import Evaluator, check_points, evaluate
from mss.scene import Obstacle, Pose, Scene, load_scene
from tests.helpers import BUNDLED_SCENE, make_mss, make_scene

H, A = 3.0, 2.0  # pulley height and half side of the square [m]
F_MIN, F_MAX, F_Z = 50.0, 800.0, 500.0


def square_scene(obstacles=(), spacing=(1.0, 1.0, 0.01)) -> Scene:
    mss = make_mss([(-A, -A, H), (A, -A, H), (A, A, H), (-A, A, H)], coupling_offset=0.3, tension_limits=(F_MIN, F_MAX), suspension_force=F_Z)
    return make_scene(mss, obstacles, low=(-1.0, -1.0, 0.0), high=(1.0, 1.0, 2.99), spacing=spacing, name="square")


def test_symmetric_square_centre_line_matches_the_closed_form():
    """On the centre line every cable carries f_z / (4 sin(elevation))."""
    scene = square_scene()
    maps = evaluate(scene)
    centre = np.isclose(maps.points[:, 0], 0) & np.isclose(maps.points[:, 1], 0)
    z = maps.points[centre, 2]
    sine = (H - z) / np.sqrt(2 * A**2 + (H - z) ** 2)
    expected = (F_Z / (4 * F_MAX) <= sine) & (sine <= F_Z / (4 * F_MIN))
    assert expected.any() and (~expected).any()
    np.testing.assert_array_equal(maps.force_feasible[centre], expected)
    tension = F_Z / (4 * sine)
    np.testing.assert_allclose(maps.tension_margin[centre], np.minimum(tension - F_MIN, F_MAX - tension), atol=1e-6)


def test_a_single_box_under_one_cable_blocks_exactly_its_shadow():
    box = Obstacle(name="crate", box=(0.4, 0.4, 0.4), pose=Pose(xyz=(-1.0, -1.0, 1.0)))
    scene = square_scene([box])
    p1 = np.array([-A, -A, H])
    # D points whose cable to p1 passes through the box centre, and points well clear of it
    through = p1 + np.outer([2.0, 2.5, 3.0], np.array([-1.0, -1.0, 1.0]) - p1)
    clear = np.array([[0.8, -0.8, 1.0], [0.5, 0.5, 0.5], [-0.8, 0.8, 1.2]])
    result = check_points(scene, np.vstack([through, clear]))
    np.testing.assert_array_equal(result.collision_free, [False] * 3 + [True] * 3)
    np.testing.assert_array_equal(result.collision.blocking_part[:3], [0, 0, 0])
    np.testing.assert_array_equal(result.collision.blocking_obstacle[:3], [0, 0, 0])


@settings(max_examples=10, deadline=None)
@given(st.floats(-0.9, 0.9), st.floats(-0.9, 0.9), st.floats(0.0, 0.5))
def test_fast_and_reference_agree_on_the_square_with_an_obstacle(x, y, yaw):
    box = Obstacle(name="crate", box=(0.5, 0.3, 0.8), pose=Pose(xyz=(x, y, 0.4), rpy=(0.0, 0.0, yaw)))
    scene = square_scene([box], spacing=(0.25, 0.25, 0.25))
    fast, reference = evaluate(scene), evaluate(scene, "reference")
    np.testing.assert_array_equal(fast.force_feasible, reference.force_feasible)
    np.testing.assert_array_equal(fast.collision_free, reference.collision_free)
    assert fast.volumes == reference.volumes


def test_bundled_scene_has_the_papers_grid_and_consistent_volumes():
    maps = evaluate(load_scene(BUNDLED_SCENE))
    assert len(maps.points) == 24633 and maps.grid.shape == (23, 21, 51)
    volumes = maps.volumes
    assert volumes["workspace"] == pytest.approx(68.75)
    assert volumes["feasible"] + volumes["infeasible"] == pytest.approx(68.75)
    assert max(volumes["collision_infeasible"], volumes["force_infeasible"]) <= volumes["infeasible"]
    assert volumes["infeasible"] <= volumes["collision_infeasible"] + volumes["force_infeasible"] + 1e-9 + maps.grid.volume(~maps.kinematic_ok)
    assert sum(maps.blocked_by.values()) >= maps.counts["collision_infeasible"]


def test_evaluator_reuse_equals_a_fresh_evaluation():
    scene = load_scene(BUNDLED_SCENE)
    evaluator = Evaluator()
    evaluator.evaluate(scene)
    for xyz, yaw in [((2.5, 2.0, 0.0), 0.5), ((3.5, 3.0, 0.0), -1.0)]:
        moved = scene.with_obstacle_pose("mockup_satellite", xyz, (0.0, 0.0, yaw))
        reused, fresh = evaluator.evaluate(moved), evaluate(moved)
        for name, array in fresh.arrays().items():
            np.testing.assert_array_equal(reused.arrays()[name], array, err_msg=name)
    assert evaluator.hits["tension"] == 2 and evaluator.hits["obstacle"] == 8 and evaluator.hits["kinematics"] == 2
    raised = scene.with_pulley_position("p1", (-0.5, -0.5, 3.7))
    for name, array in evaluate(raised).arrays().items():
        np.testing.assert_array_equal(evaluator.evaluate(raised).arrays()[name], array, err_msg=name)
