"""The contract every obstacle shape keeps (`mss.shapes`), run over every kind in `SHAPES`: its
local mesh is closed, the fast collision path equals the FCL reference for it at any pose, and
the exact map of a scene holding it contains every point the reference says collides."""

from types import SimpleNamespace

import numpy as np
import pytest
import trimesh

from mss.collision import collisions, collisions_reference
from mss.exact_map import exact_collision_map
from mss.scene import Cylinder, Obstacle, Pose, Scene, Sphere
from mss.shapes import SHAPES, shape_of
from tests.helpers import assert_same_fields, make_mss, make_scene


@pytest.fixture(scope="module")
def shape_fields(tmp_path_factory):
    """Keyword arguments of an obstacle of each kind in `SHAPES`, about 0.6 m across."""
    path = tmp_path_factory.mktemp("meshes") / "notched.stl"
    block = trimesh.creation.box(extents=(0.6, 0.4, 0.5))
    notch = trimesh.creation.box(extents=(0.3, 0.5, 0.3))
    notch.apply_translation((0.2, 0.0, 0.15))
    trimesh.boolean.difference([block, notch], engine="manifold").export(path)
    return {
        "mesh": {"mesh": path},
        "box": {"box": (0.6, 0.4, 0.5)},
        "cylinder": {"cylinder": Cylinder(radius=0.25, length=0.6)},
        "sphere": {"sphere": Sphere(radius=0.3)},
    }


def scene_with(fields) -> Scene:
    obstacle = Obstacle(name="thing", pose=Pose(xyz=(1.0, 1.0, 0.8), rpy=(0.3, -0.2, 0.7)), **fields)
    mss = make_mss([(-0.5, -0.5, 3.0), (2.5, -0.5, 3.0), (2.5, 2.5, 3.0), (-0.5, 2.5, 3.0)], coupling_offset=0.3, coupling_diameter=0.04)
    return make_scene(mss, [obstacle], low=(0.0, 0.0, 0.2), high=(2.0, 2.0, 2.2), spacing=0.1, name="shape-contract")


def test_every_shape_kind_is_covered(shape_fields):
    assert set(shape_fields) == set(SHAPES)


@pytest.mark.parametrize("kind", list(SHAPES))
def test_local_mesh_is_closed_and_bounded_by_the_shapes_box(kind, shape_fields):
    shape = scene_with(shape_fields[kind]).obstacles[0].shape
    mesh = shape.local_mesh()
    assert mesh.is_watertight and mesh.volume > 0
    low, high = mesh.bounds
    assert (low >= shape.centre - shape.half - 1e-9).all() and (high <= shape.centre + shape.half + 1e-9).all()
    assert (high - low > 1.6 * shape.half).all()  # the box is tight, not merely large


@pytest.mark.parametrize("kind", list(SHAPES))
def test_fast_path_equals_the_fcl_reference(kind, shape_fields):
    scene = scene_with(shape_fields[kind])
    rng = np.random.default_rng(7)
    surface = trimesh.sample.sample_surface(scene.obstacles[0].world_mesh(), 300, seed=7)[0]
    points = np.vstack([rng.uniform((0.0, 0.0, 0.2), (2.0, 2.0, 2.2), size=(1200, 3)), surface + rng.normal(size=(300, 3)) * 0.02])
    reference = collisions_reference(scene, points)
    assert_same_fields(collisions(scene, points), reference)
    assert 100 < (~reference.collision_free).sum() < len(points) - 100  # both verdicts are exercised


@pytest.mark.parametrize("kind", list(SHAPES))
def test_exact_map_contains_every_point_the_reference_says_collides(kind, shape_fields):
    scene = scene_with(shape_fields[kind])
    points = np.random.default_rng(8).uniform((0.0, 0.0, 0.2), (2.0, 2.0, 2.2), size=(1500, 3))
    exact = exact_collision_map(scene, workers=1)
    away = exact.surface_distance(points) > 1e-3  # `contains` is undefined on the surface
    colliding = ~collisions_reference(scene, points).collision_free
    assert colliding[away].sum() > 50
    assert exact.contains(points[colliding & away]).all()


def test_an_obstacle_without_a_known_shape_is_refused_in_one_place():
    with pytest.raises(ValueError, match="give one of mesh, box, cylinder, sphere"):
        shape_of(SimpleNamespace(name="blob", mesh=None, box=None, cylinder=None, sphere=None))
