import math

import numpy as np
import pytest
import trimesh

from mss.errors import SceneError
from mss.scene import load_scene, save_scene
from tests.helpers import DELETE, edited, scene_dict, write_scene


def test_loads_the_contract_shape(scene_file):
    scene = load_scene(scene_file)
    assert [o.kind for o in scene.obstacles] == ["mesh", "box"]
    assert scene.mss.pulley_positions.shape == (4, 3)
    assert scene.mss.suspension_force_range == (500.0, 500.0)
    assert scene.obstacles[0].mesh.is_absolute()
    np.testing.assert_allclose(scene.obstacles[1].transform[:3, 3], [1.0, 4.0, 0.45])


def test_save_then_load_is_equal_and_keeps_kinds(scene_file, tmp_path):
    scene = load_scene(scene_file)
    other = tmp_path / "elsewhere"
    other.mkdir()
    save_scene(scene, other / "copy.yaml")
    text = (other / "copy.yaml").read_text()
    assert "box:" in text and "../meshes/block.stl" in text
    assert load_scene(other / "copy.yaml") == scene


def test_force_range_and_modified_copies(scene_file):
    scene = load_scene(scene_file)
    moved = scene.with_obstacle_pose("table", [2.0, 2.0, 0.45], [0, 0, 1.0])
    assert moved.obstacle("table").pose.xyz == (2.0, 2.0, 0.45)
    assert scene.obstacle("table").pose.xyz == (1.0, 4.0, 0.45)
    raised = scene.with_pulley_position("p2", [6.0, -0.5, 3.7])
    assert raised.mss.pulley_positions[1, 2] == 3.7
    with pytest.raises(KeyError, match="p1, p2, p3, p4"):
        scene.with_pulley_position("p9", [0, 0, 0])


def test_an_obstacle_keeps_its_mesh_body_and_a_copy_with_another_mesh_makes_its_own(scene_file):
    scene = load_scene(scene_file)
    block = scene.obstacle("block")
    twice = block.model_copy(update={"scale": 2.0})
    assert block.model_copy(update={"pose": block.pose.model_copy(update={"xyz": (1.0, 1.0, 0.0)})}).shape is block.shape
    assert twice.mesh_body is not block.mesh_body and block.model_copy().mesh_body is block.mesh_body
    np.testing.assert_allclose(np.ptp(twice.shape.mesh.vertices, axis=0), 2 * np.ptp(block.shape.mesh.vertices, axis=0))
    assert load_scene(scene_file) == scene  # what is kept is no part of the value


BAD_SCENES = [
    (("mss", "cable_diameter"), DELETE, "mss.cable_diameter: required key is missing"),
    (("mss", "cable_diamter"), 0.02, "did you mean 'cable_diameter'"),
    (("mss", "cable_diameter"), "thick", "mss.cable_diameter"),
    (("mss", "cable_diameter"), -0.02, "mss.cable_diameter"),
    (("mss", "platform_diameter"), 0.0, "mss.platform_diameter"),
    (("mss", "tension_limits"), [900.0, 800.0], "f_min must be below f_max"),
    (("mss", "tension_limits"), [-1.0, 800.0], "f_min must be >= 0"),
    (("mss", "suspension_force"), [600.0, 400.0], "range is reversed"),
    (("mss", "suspension_force"), 0.0, "mss.suspension_force"),
    (("mss", "suspension_force"), math.nan, "finite"),
    (("workspace", "min"), [0.0, 6.0, 0.5], "min must be below max"),
    (("workspace", "spacing"), [0.25, 0.0, 0.05], "workspace.spacing"),
    (("workspace", "max"), [5.5, math.inf, 3.0], "finite"),
    (("obstacles", 1, "name"), "block", "duplicate name 'block'"),
    (("obstacles", 1, "box"), [1.0, 1.0], "obstacles[1] (table).box"),
    (("obstacles", 1, "sphere"), {"radius": 0.3}, "exactly one of"),
    (("obstacles", 0, "mesh"), "meshes/missing.stl", "meshes/missing.stl"),
    (("mss", "pulleys"), [{"name": "p1", "position": [0, 0, 3]}], "mss.pulleys"),
]


@pytest.mark.parametrize("keys, value, expected", BAD_SCENES)
def test_bad_scene_is_refused_with_one_line_naming_the_key(tmp_path, keys, value, expected):
    path = write_scene(tmp_path, edited(scene_dict(), keys, value))
    with pytest.raises(SceneError) as caught:
        load_scene(path)
    message = str(caught.value)
    assert expected in message
    assert message.startswith(str(path)) and "\n" not in message


def test_malformed_yaml_names_the_line(tmp_path):
    path = write_scene(tmp_path, text="name: x\nmss: [unclosed\n")
    with pytest.raises(SceneError, match=r"line \d+, column \d+: malformed YAML"):
        load_scene(path)


@pytest.mark.parametrize(
    "mesh, expected",
    [
        (b"", "cannot be read|empty"),
        (None, "not watertight"),
    ],
)
def test_bad_mesh_files_are_refused(tmp_path, mesh, expected):
    path = write_scene(tmp_path)
    target = tmp_path / "meshes" / "block.stl"
    if mesh is None:
        box = trimesh.creation.box()
        box.update_faces(np.arange(len(box.faces)) != 0)  # punch a hole
        box.export(target)
    else:
        target.write_bytes(mesh)
    with pytest.raises(SceneError, match=expected) as caught:
        load_scene(path)
    assert "obstacles[0] (block).mesh 'meshes/block.stl'" in str(caught.value)
