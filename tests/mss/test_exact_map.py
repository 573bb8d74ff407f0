"""The exact collision map: closed and clipped, equal to the FCL reference away from its surface,
the limit of the grid volumes, exact decomposition of non-convex meshes (the command, `evaluate
--collision-map exact`: tests/layout_opt/test_evaluate_command.py)."""

import manifold3d
import numpy as np
import pytest
import trimesh

from mss.collision import collisions, collisions_reference
from mss.convex_decomposition import convex_pieces
from mss.exact_map import OUTPUT_GROWTH, exact_collision_map, output_mesh
from mss.solids import GROWTH_TOLERANCE, hull, to_manifold
from mss.grid import workspace_grid
from mss.scene import Obstacle, Pose, Sphere
from tests.helpers import EXACT_BOX, EXACT_PULLEYS, exact_map_scene, l_shape

SURFACE_BAND = 1e-3  # [m] points nearer than this to the map's surface are not compared
BOX_MIN, BOX_MAX = EXACT_BOX


@pytest.fixture(scope="module")
def mesh_path(tmp_path_factory):
    path = tmp_path_factory.mktemp("meshes") / "l_shape.stl"
    l_shape().export(path)
    return path


@pytest.fixture(scope="module")
def scene(mesh_path):
    return exact_map_scene(mesh_path)


@pytest.fixture(scope="module")
def exact(scene):
    return exact_collision_map(scene, workers=1)


def test_map_is_a_closed_mesh_inside_the_workspace_box(exact):
    mesh = exact.mesh
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume == pytest.approx(exact.volume, rel=1e-9)
    assert 0 < exact.volume < np.prod(np.subtract(BOX_MAX, BOX_MIN))
    assert (mesh.bounds[0] >= np.array(BOX_MIN) - 1e-6).all() and (mesh.bounds[1] <= np.array(BOX_MAX) + 1e-6).all()
    # the obstacle crossing x = 2 leaves a cut face on that side of the box
    on_face = np.isclose(mesh.triangles_center[:, 0], BOX_MAX[0], atol=1e-6)
    assert mesh.area_faces[on_face].sum() > 0.01
    assert max(exact.excess.values()) <= GROWTH_TOLERANCE
    assert exact.pieces["l_shape"] >= 2 and exact.pieces["per_triangle"] == 0
    assert all(0 < bound < 5e-3 for bound in exact.d_space_bound.values())  # (cable + obstacle excess) x lever
    assert max(exact.d_space_bound.values()) < exact.over_reach < 5e-3


def _far_from_surface_agree(exact, scene, points):
    reference = collisions_reference(scene, points)
    far = exact.surface_distance(points) > SURFACE_BAND
    inside = exact.contains(points)
    disagree = far & (inside != ~reference.collision_free)
    return far, inside, reference, disagree


def test_agrees_with_the_fcl_reference_at_grid_points_away_from_its_surface(exact, scene):
    grid = workspace_grid(scene.workspace)
    far, inside, _, disagree = _far_from_surface_agree(exact, scene, grid.points)
    assert far.mean() > 0.8  # the band excludes little (grid points on the box faces touching W_c)
    assert (inside & far).sum() > 200 and (~inside & far).sum() > 200
    assert not disagree.any(), grid.points[disagree][:5]


def test_agrees_with_the_fcl_reference_at_random_points(exact, scene):
    rng = np.random.default_rng(7)
    points = rng.uniform(BOX_MIN, BOX_MAX, size=(15_000, 3))
    far, inside, reference, disagree = _far_from_surface_agree(exact, scene, points)
    assert not disagree.any(), points[disagree][:5]
    # every part is exercised: cables, platform and rod block some far points
    parts = set(reference.blocking_part[far & inside].tolist())
    assert {0, 1, 2, 3} <= parts and len(parts) >= 5


def test_random_points_inside_the_mesh_obstacle_and_behind_it_are_in_the_map(exact, scene, mesh_path):
    """Points inside the L (D inside an obstacle) and deep in a cable's shadow are collisions."""
    obstacle = scene.obstacle("l_shape")
    centre = obstacle.world_mesh().centroid
    assert exact.contains(centre[None])[0]
    pulley = np.array(EXACT_PULLEYS[0])
    behind = pulley + 1.3 * (centre - pulley)
    if (behind >= BOX_MIN).all() and (behind <= BOX_MAX).all():
        assert exact.contains(behind[None])[0]


def test_grid_volume_converges_to_the_exact_volume(mesh_path):
    """|grid volume - exact volume| shrinks as the spacing halves (fast grid path)."""
    scene = exact_map_scene(mesh_path, rod=False)
    exact = exact_collision_map(scene, workers=1)
    errors = []
    for spacing in (0.2, 0.1, 0.05, 0.025):
        grid = workspace_grid(scene.workspace.model_copy(update={"spacing": (spacing,) * 3}))
        free = collisions(scene, grid.points).collision_free
        errors.append(abs(grid.volume(~free) - exact.volume))
    assert errors[-1] < errors[0] / 3 and errors[-1] < errors[1]
    assert errors[-1] / exact.volume < 0.03, errors


def _check_pieces(mesh: trimesh.Trimesh):
    solid = to_manifold(mesh.vertices, mesh.faces)
    pieces, leftovers, excess = convex_pieces(solid)
    hull_volumes = [hull(v).volume() for v in pieces]
    assert not leftovers and excess <= 1e-6
    assert sum(hull_volumes) == pytest.approx(mesh.volume, rel=1e-9)
    union = manifold3d.Manifold.batch_boolean([hull(v) for v in pieces], manifold3d.OpType.Add)
    assert union.volume() == pytest.approx(mesh.volume, rel=1e-9)  # pieces do not overlap
    assert (solid ^ union).volume() == pytest.approx(mesh.volume, rel=1e-9)  # and cover the mesh
    return pieces


def test_non_convex_meshes_are_cut_into_exact_convex_pieces():
    assert len(_check_pieces(l_shape())) == 2
    # a U (a box with a slot) and a ring (an annulus: every inner edge is a notch)
    outer = trimesh.creation.box(extents=(1.0, 0.6, 0.6))
    slot = trimesh.creation.box(extents=(0.4, 1.0, 0.5))
    slot.apply_translation((0.0, 0.0, 0.2))
    u_shape = trimesh.boolean.difference([outer, slot], engine="manifold")
    assert len(_check_pieces(u_shape)) == 3
    ring = trimesh.creation.annulus(r_min=0.2, r_max=0.3, height=0.1, sections=16)
    assert len(_check_pieces(ring)) >= 3


def test_a_pulley_inside_a_grown_obstacle_fills_the_box(mesh_path):
    scene = exact_map_scene(mesh_path)
    ball = Obstacle(name="at_pulley", sphere=Sphere(radius=0.1), pose=Pose(xyz=EXACT_PULLEYS[2]))
    result = exact_collision_map(scene.model_copy(update={"obstacles": [ball]}), workers=1)
    assert result.pulley_blocked == (2,)
    assert result.volume == pytest.approx(np.prod(np.subtract(BOX_MAX, BOX_MIN)))


def test_no_obstacles_give_an_empty_map(mesh_path):
    result = exact_collision_map(exact_map_scene(mesh_path).model_copy(update={"obstacles": []}), workers=1)
    assert result.volume == 0.0 and len(result.mesh.faces) == 0
    assert not result.contains(np.array([[1.0, 1.0, 1.0]]))[0]


def test_a_solid_touching_itself_along_an_edge_comes_out_closed():
    """Two shadows meeting edge to edge: welded, the edge has four faces; the map is bridged there
    (the seed-2 scene of test_safe_maps met this) and only grows, by at most OUTPUT_GROWTH."""
    touching = manifold3d.Manifold.cube((1, 1, 1)) + manifold3d.Manifold.cube((1, 1, 1)).translate((1, 1, 0))
    mesh = output_mesh(touching)
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert 2.0 <= mesh.volume <= 2.0 + 8 * OUTPUT_GROWTH**2
    points = np.random.default_rng(0).random((2000, 3)) * [2, 2, 1]
    in_cubes = ((points[:, 0] < 1) & (points[:, 1] < 1)) | ((points[:, 0] > 1) & (points[:, 1] > 1))
    assert mesh.contains(points)[in_cubes].all()


def test_worker_processes_give_the_same_map(scene, exact):
    parallel = exact_collision_map(scene, workers=2)
    assert parallel.volume == exact.volume
    np.testing.assert_array_equal(parallel.mesh.vertices, exact.mesh.vertices)
