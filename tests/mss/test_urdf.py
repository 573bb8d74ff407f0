import io
import xml.etree.ElementTree as ET

import numpy as np
import yourdfpy
from hypothesis import given, settings
from hypothesis import strategies as st

from mss.scene import load_scene
from mss.urdf import build_urdf, joint_configuration


def test_reversed_tree_structure(scene_file):
    root = ET.fromstring(build_urdf(load_scene(scene_file)))
    joints = {j.get("name"): (j.get("type"), j.find("parent").get("link"), j.find("child").get("link")) for j in root.iter("joint")}
    assert joints["d_x"] == ("prismatic", "world", "d_x_link")
    assert joints["d_z"] == ("prismatic", "d_y_link", "D")
    assert joints["cable_1_azimuth"] == ("revolute", "D", "cable_1_azimuth_link")
    assert joints["cable_4_inclination"] == ("revolute", "cable_4_azimuth_link", "cable_4")
    assert joints["cable_2_length"] == ("prismatic", "cable_2", "pulley_2")
    assert len(joints) == 3 + 4 * 3
    assert root.find("link[@name='D']/collision/geometry/sphere").get("radius") == "0.025"
    assert root.find("link[@name='cable_1']/collision/geometry/cylinder").get("radius") == "0.01"


def test_ik_closes_every_loop_for_thousands_of_points(scene_file):
    scene = load_scene(scene_file)
    robot = yourdfpy.URDF.load(io.StringIO(build_urdf(scene)))
    rng = np.random.default_rng(7)
    points = rng.uniform([-3.0, -3.0, -1.0], [8.0, 8.0, 3.45], size=(2000, 3))
    pulleys = scene.mss.pulley_positions
    worst = 0.0
    for d in points:
        robot.update_cfg(joint_configuration(scene, d))
        worst = max(worst, np.abs(robot.get_transform("D", "world")[:3, 3] - d).max())
        for i, pulley in enumerate(pulleys, start=1):
            worst = max(worst, np.abs(robot.get_transform(f"pulley_{i}", "world")[:3, 3] - pulley).max())
    assert worst < 1e-9


@settings(max_examples=30, deadline=None)
@given(st.tuples(st.floats(-5, 10), st.floats(-5, 10), st.floats(-2, 3.4)))
def test_configuration_names_every_movable_joint(module_scene_file, d):
    scene = load_scene(module_scene_file)
    root = ET.fromstring(build_urdf(scene))
    movable = {j.get("name") for j in root.iter("joint") if j.get("type") != "fixed"}
    assert set(joint_configuration(scene, d)) == movable
