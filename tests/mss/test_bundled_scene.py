"""The bundled lab scene `scenes/oos_lab/`: it loads, its meshes are sound, it sits in the lab,
and `scenes/make_oos_lab.py` regenerates it byte for byte."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mss.scene import load_scene

REPO = Path(__file__).resolve().parents[2]
SCENE_FOLDER = REPO / "scenes" / "oos_lab"
SCENE_FILE = SCENE_FOLDER / "scene.yaml"
GENERATOR = REPO / "scenes" / "make_oos_lab.py"

OBSTACLES = {"mockup_satellite", "manipulator_base", "fixture_table", "equipment_rack", "camera_tripod"}
FLOOR_X = (-0.5, 6.0)  # m, the lab floor footprint the pulleys span
FLOOR_Y = (-0.5, 5.5)
CEILING_CLEARANCE_Z = 3.0  # m, every obstacle stays below this


@pytest.fixture(scope="module")
def scene():
    return load_scene(SCENE_FILE)


def test_scene_has_four_pulleys_and_the_five_obstacles(scene):
    assert scene.name == "oos-lab"
    assert [p.name for p in scene.mss.pulleys] == ["p1", "p2", "p3", "p4"]
    assert {o.name for o in scene.obstacles} == OBSTACLES


def test_workspace_is_the_papers_box(scene):
    assert scene.workspace.min == (0.0, 0.0, 0.5)
    assert scene.workspace.max == (5.5, 5.0, 3.0)
    assert scene.workspace.spacing == (0.25, 0.25, 0.05)


def test_scene_mixes_obj_stl_meshes_and_a_primitive(scene):
    suffixes = {o.mesh.suffix.lower() for o in scene.obstacles if o.kind == "mesh"}
    assert ".obj" in suffixes and ".stl" in suffixes
    assert any(o.kind != "mesh" for o in scene.obstacles)
    assert scene.obstacle("fixture_table").kind == "box"


@pytest.mark.parametrize("name", sorted(OBSTACLES))
def test_obstacle_mesh_is_one_closed_solid(scene, name):
    mesh = scene.obstacle(name).local_mesh()
    assert mesh.is_watertight
    assert mesh.volume > 0
    assert mesh.body_count == 1


@pytest.mark.parametrize("name", sorted(OBSTACLES))
def test_obstacle_stands_on_the_floor_inside_the_lab(scene, name):
    (x_low, y_low, z_low), (x_high, y_high, z_high) = scene.obstacle(name).world_mesh().bounds
    assert FLOOR_X[0] <= x_low and x_high <= FLOOR_X[1]
    assert FLOOR_Y[0] <= y_low and y_high <= FLOOR_Y[1]
    assert z_high < CEILING_CLEARANCE_Z
    assert z_low == pytest.approx(0.0, abs=1e-6)


def test_mesh_frames_have_their_origin_at_the_floor_centre(scene):
    for obstacle in scene.obstacles:
        if obstacle.kind != "mesh":
            continue
        assert obstacle.pose.xyz[2] == 0.0
        low, high = obstacle.local_mesh().bounds
        assert low[2] == pytest.approx(0.0, abs=1e-6)
        assert low[0] < 0 < high[0] and low[1] < 0 < high[1], obstacle.name


def test_regenerating_gives_the_committed_scene(tmp_path):
    """The script rebuilds the committed scene: the same YAML bytes and the same solids.

    Mesh bytes are compared as geometry (volume, area, bounds), since another trimesh or
    manifold3d version may triangulate the same solid differently.
    """
    environment = {**os.environ, "PYTHONPATH": str(REPO)}  # the script imports mss, installed or not
    subprocess.run([sys.executable, str(GENERATOR), str(tmp_path)], check=True, capture_output=True, env=environment)
    committed = sorted(p.relative_to(SCENE_FOLDER) for p in SCENE_FOLDER.rglob("*") if p.is_file())
    generated = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*") if p.is_file())
    assert generated == committed
    assert (tmp_path / "scene.yaml").read_bytes() == SCENE_FILE.read_bytes()
    for obstacle, regenerated in zip(load_scene(SCENE_FILE).obstacles, load_scene(tmp_path / "scene.yaml").obstacles):
        if obstacle.kind != "mesh":
            continue
        old, new = obstacle.local_mesh(), regenerated.local_mesh()
        assert new.volume == pytest.approx(old.volume, rel=1e-9), obstacle.name
        assert new.area == pytest.approx(old.area, rel=1e-9), obstacle.name
        np.testing.assert_allclose(new.bounds, old.bounds, atol=1e-9, err_msg=obstacle.name)
