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
    assert len(joints) == 3 + 4 * 3 + 4  # and the fixed pulley anchors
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


def _robot_tools_pulley_positions(urdf_path, scene, d):
    """{tool: (pulley link positions, anchor frame positions, masses of moving bodies)} at D = d."""
    import mujoco
    import pinocchio

    config = joint_configuration(scene, d)
    count = len(scene.mss.pulleys)
    model = mujoco.MjModel.from_xml_path(str(urdf_path))
    data = mujoco.MjData(model)
    for name, value in config.items():
        data.qpos[model.joint(name).qposadr[0]] = value
    mujoco.mj_kinematics(model, data)
    moving = model.body_jntnum > 0  # every moving link of the tree has its own joint
    found = {
        "mujoco": (
            [data.body(f"pulley_{i}").xpos.copy() for i in range(1, count + 1)],
            [data.body(f"pulley_{i}_anchor").xpos.copy() for i in range(1, count + 1)],
            model.body_mass[moving],
        )
    }
    pin_model = pinocchio.buildModelFromUrdf(str(urdf_path))
    pin_data = pin_model.createData()
    q = pinocchio.neutral(pin_model)
    for name, value in config.items():
        q[pin_model.joints[pin_model.getJointId(name)].idx_q] = value
    pinocchio.framesForwardKinematics(pin_model, pin_data, q)
    frame = lambda name: pin_data.oMf[pin_model.getFrameId(name)].translation.copy()  # noqa: E731
    found["pinocchio"] = (
        [frame(f"pulley_{i}") for i in range(1, count + 1)],
        [frame(f"pulley_{i}_anchor") for i in range(1, count + 1)],
        np.array([pin_model.inertias[j].mass for j in range(1, pin_model.njoints)]),
    )
    robot = yourdfpy.URDF.load(str(urdf_path))
    robot.update_cfg(config)
    found["yourdfpy"] = (
        [robot.get_transform(f"pulley_{i}", "world")[:3, 3] for i in range(1, count + 1)],
        [robot.get_transform(f"pulley_{i}_anchor", "world")[:3, 3] for i in range(1, count + 1)],
        np.array([robot.link_map[j.child].inertial.mass for j in robot.robot.joints if j.type != "fixed"]),
    )
    return found


def test_mujoco_pinocchio_and_yourdfpy_load_it_with_the_layouts_pulleys(tmp_path, scene_file):
    """Every moving link has mass in all three tools; the anchors are this layout's pulleys."""
    scene = load_scene(scene_file)
    moved = scene.with_pulley_position("p2", [6.3, -0.8, 3.2])
    files = {}
    for label, layout in (("scene", scene), ("moved", moved)):
        files[label] = tmp_path / f"{label}.urdf"
        files[label].write_text(build_urdf(layout))
        for d in ([2.0, 2.0, 1.5], [4.7, 0.6, 2.9]):
            for tool, (pulley_links, anchors, masses) in _robot_tools_pulley_positions(files[label], layout, d).items():
                np.testing.assert_allclose(anchors, layout.mss.pulley_positions, atol=1e-12, err_msg=tool)
                np.testing.assert_allclose(pulley_links, layout.mss.pulley_positions, atol=1e-9, err_msg=tool)
                assert len(masses) == 3 + 4 * 3 and masses.min() >= 1e-3 and masses.max() < 5.0, tool
    assert files["scene"].read_text() != files["moved"].read_text()
    root = ET.fromstring(files["moved"].read_text())
    anchor = root.find("joint[@name='pulley_2_anchor_joint']")
    assert (anchor.get("type"), anchor.find("parent").get("link")) == ("fixed", "world")
    assert anchor.find("origin").get("xyz") == "6.3 -0.8 3.2"
