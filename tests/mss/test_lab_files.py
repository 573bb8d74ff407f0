"""lab.urdf and lab.scene read back (yourdfpy; the planning-scene parser) give the scene's poses,
sizes and meshes; the parser refuses text that leaves the format."""

import re

import numpy as np
import pytest
import trimesh
import yourdfpy

from mss.evaluate import evaluate
from mss.lab_files import lab_urdf, planning_scene_text, read_planning_scene
from mss.maps import map_meshes, write_stl
from mss.scene import load_scene
from tests.helpers import scene_dict, write_scene


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    """A scene with every obstacle kind (a scaled, tilted mesh too), its maps written as STL."""
    folder = tmp_path_factory.mktemp("lab")
    data = scene_dict()
    data["obstacles"] += [
        {"name": "pole", "cylinder": {"radius": 0.1, "length": 2.0}, "pose": {"xyz": [4.5, 1.0, 1.0], "rpy": [0.2, 0.0, 0.0]}},
        {"name": "ball", "sphere": {"radius": 0.3}, "pose": {"xyz": [1.5, 1.0, 2.0]}},
        {"name": "small_block", "mesh": "meshes/block.stl", "scale": 0.5, "pose": {"xyz": [2.0, 1.0, 0.0], "rpy": [0.1, -0.3, 2.0]}},
    ]
    scene = load_scene(write_scene(folder, data))
    meshes = {stem: mesh for stem, mesh in map_meshes(evaluate(scene)).items() if stem in ("collision_map", "force_map_E")}
    for stem, mesh in meshes.items():
        write_stl(mesh, folder / f"{stem}.stl")
    (folder / "lab.urdf").write_text(lab_urdf(scene, {stem: f"{stem}.stl" for stem in meshes}, folder))
    (folder / "lab.scene").write_text(planning_scene_text(scene, meshes))
    return folder, scene, meshes


def _sizes(obstacle):
    return {"box": obstacle.box, "cylinder": (obstacle.cylinder.radius, obstacle.cylinder.length) if obstacle.cylinder else None,
            "sphere": (obstacle.sphere.radius,) if obstacle.sphere else None}[obstacle.kind]


def test_lab_urdf_gives_the_obstacles_and_maps_in_yourdfpy(lab):
    folder, scene, meshes = lab
    robot = yourdfpy.URDF.load(str(folder / "lab.urdf"), build_collision_scene_graph=True, load_collision_meshes=True)
    assert set(robot.link_map) == {"world", *(o.name for o in scene.obstacles), *meshes}
    for obstacle in scene.obstacles:
        np.testing.assert_allclose(robot.get_transform(obstacle.name, "world"), obstacle.transform, atol=1e-12)
        geometry = robot.link_map[obstacle.name].collisions[0].geometry
        if obstacle.kind == "box":
            np.testing.assert_array_equal(geometry.box.size, obstacle.box)
        elif obstacle.kind == "cylinder":
            assert (geometry.cylinder.radius, geometry.cylinder.length) == _sizes(obstacle)
        elif obstacle.kind == "sphere":
            assert geometry.sphere.radius == obstacle.sphere.radius
        else:
            placed = _collision_mesh(robot, obstacle.name)
            np.testing.assert_allclose(placed.vertices, obstacle.world_mesh().vertices, atol=1e-6)  # STL is float32
    for stem, mesh in meshes.items():
        loaded = _collision_mesh(robot, stem)
        assert loaded.is_watertight and loaded.volume == pytest.approx(mesh.volume, rel=1e-6)
        np.testing.assert_allclose(loaded.bounds, mesh.bounds, atol=1e-6)
        np.testing.assert_allclose(robot.get_transform(stem, "world"), np.eye(4))


def _collision_mesh(robot, link) -> trimesh.Trimesh:
    """The (single) collision geometry of `link` as yourdfpy loaded it, placed in the lab frame."""
    graph = robot.collision_scene.graph
    node = next(node for node in graph.nodes_geometry if graph.transforms.parents.get(node) == link)
    transform, geometry = graph[node]
    return robot.collision_scene.geometry[geometry].copy().apply_transform(transform)


def test_planning_scene_reads_back_with_the_scene_poses_sizes_and_meshes(lab):
    folder, scene, meshes = lab
    name, objects = read_planning_scene((folder / "lab.scene").read_text())
    assert name == scene.name
    assert list(objects) == [*(o.name for o in scene.obstacles), *meshes]
    for obstacle in scene.obstacles:
        found = objects[obstacle.name]
        np.testing.assert_allclose(found.pose, obstacle.transform, atol=1e-12)
        (shape,) = found.shapes
        np.testing.assert_allclose(shape.pose, np.eye(4), atol=1e-15)
        assert shape.kind == obstacle.kind
        if obstacle.kind == "mesh":
            local = obstacle.local_mesh()
            np.testing.assert_array_equal(shape.vertices, local.vertices)
            np.testing.assert_array_equal(shape.triangles, local.faces)
            world = trimesh.Trimesh(shape.vertices, shape.triangles).apply_transform(found.pose)
            np.testing.assert_allclose(world.bounds, obstacle.world_mesh().bounds, atol=1e-9)
        else:
            assert shape.sizes == tuple(_sizes(obstacle))
    for stem, mesh in meshes.items():
        (shape,) = objects[stem].shapes
        np.testing.assert_array_equal(objects[stem].pose, np.eye(4))
        assert trimesh.Trimesh(shape.vertices, shape.triangles).volume == pytest.approx(mesh.volume, rel=1e-12)


@pytest.mark.parametrize(
    "text, where",
    [
        ("lab\n* a\n0 0 0\n0 0 0 1\n1\nbox\n1 2\n", "line 7: expected 3 numbers"),
        ("lab\n* a\n0 0 0\n0 0 0 1\n1\ncone_of_doom\n1 2\n", "line 6: unknown shape type"),
        ("lab\nbox\n", "line 2: expected '* object id'"),
        ("lab\n* a\n0 0 0\n0 0 0 1\n0\n0\n", "ends before the closing '.'"),
    ],
)
def test_parser_refuses_text_off_the_format(text, where):
    with pytest.raises(ValueError, match=re.escape(where)):
        read_planning_scene(text)
