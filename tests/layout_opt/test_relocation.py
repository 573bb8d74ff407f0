"""Relocation effort: corner travel of each moved obstacle's own-frame box plus each pulley's shift."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from layout_opt.relocation import RelocationEffort, box_corners, local_box
from mss.geometry import pose_matrix, transform_points
from mss.scene import Scene
from tests.helpers import scene_dict

coordinate = st.floats(-3.0, 3.0, allow_nan=False)
angle = st.floats(-math.pi, math.pi, allow_nan=False)


def lab() -> Scene:
    return Scene.model_validate({**scene_dict(), "obstacles": [scene_dict()["obstacles"][1]]})  # the table, a box


def test_the_baseline_costs_nothing():
    scene = lab()
    assert RelocationEffort(scene, ["table"])(scene) == 0.0


@given(coordinate, coordinate, coordinate)
def test_a_translation_costs_the_distance_moved(dx, dy, dz):
    scene = lab()
    x, y, z = scene.obstacle("table").pose.xyz
    moved = scene.with_obstacle_pose("table", [x + dx, y + dy, z + dz], scene.obstacle("table").pose.rpy)
    assert math.isclose(RelocationEffort(scene, ["table"])(moved), math.hypot(dx, dy, dz), rel_tol=1e-9, abs_tol=1e-12)


@given(angle)
def test_a_turn_in_place_costs_what_the_far_corners_travel(turn):
    scene = lab()
    pose = scene.obstacle("table").pose
    turned = scene.with_obstacle_pose("table", pose.xyz, [0.0, 0.0, pose.rpy[2] + turn])
    half_diagonal = math.hypot(1.2 / 2, 0.8 / 2)  # the box is 1.2 x 0.8 x 0.9, centred on its pose
    chord = 2 * half_diagonal * abs(math.sin(turn / 2))
    assert math.isclose(RelocationEffort(scene, ["table"])(turned), chord, rel_tol=1e-9, abs_tol=1e-12)


@settings(max_examples=40)
@given(st.tuples(coordinate, coordinate, coordinate), st.tuples(angle, angle, angle),
       st.tuples(coordinate, coordinate, coordinate))
def test_agrees_with_the_corners_of_the_tessellated_box_and_adds_pulley_shifts(xyz, rpy, shift):
    """Reference: the bounding box of the obstacle's own mesh, its corners moved by the two poses."""
    scene = lab()
    moved = scene.with_obstacle_pose("table", xyz, rpy)
    p1 = np.array(scene.mss.pulleys[0].position)
    moved = moved.with_pulley_position("p1", p1 + np.array(shift))
    obstacle = scene.obstacle("table")
    corners = obstacle.local_mesh().bounding_box.vertices
    before = transform_points(obstacle.transform, corners)
    after = transform_points(pose_matrix(xyz, rpy), corners)
    expected = np.linalg.norm(after - before, axis=1).max() + np.linalg.norm(shift)
    assert math.isclose(RelocationEffort(scene, ["table"])(moved), expected, rel_tol=1e-9, abs_tol=1e-12)


def test_primitive_boxes_are_exact(tmp_path):
    data = scene_dict()
    data["obstacles"] = [
        {"name": "pole", "cylinder": {"radius": 0.1, "length": 2.0}, "pose": {"xyz": [2.0, 2.0, 1.0], "rpy": [0, 0, 0]}},
        {"name": "ball", "sphere": {"radius": 0.3}, "pose": {"xyz": [3.0, 3.0, 1.0], "rpy": [0, 0, 0]}},
    ]
    scene = Scene.model_validate(data)
    assert np.allclose(local_box(scene.obstacle("pole")), [[-0.1, -0.1, -1.0], [0.1, 0.1, 1.0]])
    assert np.allclose(local_box(scene.obstacle("ball")), [[-0.3] * 3, [0.3] * 3])
    assert len(box_corners(*local_box(scene.obstacle("ball")))) == 8
    tipped = scene.with_obstacle_pose("pole", [2.0, 2.0, 1.0], [math.pi / 2, 0.0, 0.0])  # the pole laid down about x
    corner = np.array([0.1, 0.1, 1.0])  # the farthest corner travels from (0.1, 0.1, 1) to (0.1, -1, 0.1)
    expected = np.linalg.norm(corner - np.array([0.1, -1.0, 0.1]))
    assert math.isclose(RelocationEffort(scene, ["pole", "ball"])(tipped), expected, rel_tol=1e-9)
