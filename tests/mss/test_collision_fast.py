"""The structures of the collision fast path, each against a reference beside it: culling blocks,
the column-wise combine, the closed-form segment-box distance, the inside/outside voxel sides,
and the cases the rays now settle without FCL (D on a face, grazing cables, a pulley inside)."""

import math

import numpy as np
import pytest
import trimesh
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from mss.collision import collisions, collisions_reference, combine_columns, combine_obstacle_parts
from mss.collision.checker import ObstacleChecker
from mss.collision.culling import point_blocks
from mss.collision.mesh_structures import SIDE_INSIDE, SIDE_NEAR, shell_prisms, side
from mss.meshes import load_mesh_body
from mss.shapes import Box, MeshShape
from mss.scene import Obstacle, Pose
from tests.helpers import assert_same_fields, make_mss, make_scene


@pytest.fixture
def no_fcl(monkeypatch):
    """Fail if the fast path falls back to FCL."""

    def refuse(self, part, rows):
        raise AssertionError(f"FCL asked about {len(rows)} points for part {part.index}")

    monkeypatch.setattr(ObstacleChecker, "fcl_decide", refuse)


# --- culling blocks --------------------------------------------------------------------------


@settings(deadline=None, max_examples=40)
@given(seed=st.integers(0, 2**31), n=st.integers(1, 3000), flat=st.sampled_from([None, 0, 1, 2]))
def test_blocks_partition_the_points_and_hold_them_within_their_radius(seed, n, flat):
    rng = np.random.default_rng(seed)
    columns = rng.uniform(-3.0, 5.0, size=(3, n)) * rng.uniform(0.01, 2.0, size=(3, 1))
    if flat is not None:
        columns[flat] = 1.25  # all points in one plane
    blocks = point_blocks(columns)
    assert np.array_equal(np.sort(blocks.order), np.arange(n))
    sizes = np.diff(blocks.starts)
    assert (sizes > 0).all() and sizes.sum() == n
    owner = np.repeat(np.arange(len(sizes)), sizes)
    gap = columns[:, blocks.order] - blocks.centres[:, owner]
    assert (np.sqrt((gap**2).sum(axis=0)) <= blocks.radii[owner]).all()
    chosen = rng.random(len(sizes)) < 0.3
    expected = np.sort(blocks.order[np.isin(owner, np.flatnonzero(chosen))])
    assert np.array_equal(np.sort(blocks.points(chosen)), expected)


def test_writable_points_are_not_cached_under_their_identity(mesh_files):
    """A writable array changed in place between two calls gives the fresh result."""
    cube = Obstacle(name="cube", mesh=mesh_files["box"], pose=Pose(xyz=(0.5, 0.5, 0.5)))
    scene = make_scene(make_mss([(-1.0, -1.0, 3.0), (2.0, -1.0, 3.0), (0.5, 2.0, 3.0)]), [cube])
    points = np.random.default_rng(1).uniform(-0.5, 1.5, size=(400, 3))
    collisions(scene, points)
    points += 0.3
    assert_same_fields(collisions(scene, points), collisions(scene, points.copy()))


# --- combining the obstacles' columns --------------------------------------------------------


@settings(deadline=None, max_examples=60)
@given(seed=st.integers(0, 2**31), n=st.integers(0, 200), n_obstacles=st.integers(0, 6))
def test_combine_columns_equals_the_reference_combine(seed, n, n_obstacles):
    table = np.random.default_rng(seed).integers(-1, 6, size=(n, n_obstacles))
    table[table > 2] = -1  # mostly free
    assert_same_fields(combine_columns(list(table.T), n), combine_obstacle_parts(table))


# --- segment-box distance ----------------------------------------------------------------------


@settings(deadline=None, max_examples=40)
@given(seed=st.integers(0, 2**31))
def test_segment_box_distance_is_the_minimum_over_the_segment(seed):
    rng = np.random.default_rng(seed)
    half = rng.uniform(0.05, 1.0, size=3)
    start = rng.uniform(-2.0, 2.0, size=(3, 300))
    axis = rng.normal(size=(3, 300)) * rng.uniform(0.0, 3.0, size=300)
    axis[:, :10] = 0.0  # points
    axis[:, 10:20] = np.array([[1.0], [0.0], [0.0]]) * rng.uniform(0.1, 2.0, size=10)  # along a face
    distance = Box(2 * half).segment_distance(start, axis)
    s = np.linspace(0.0, 1.0, 2001)
    sampled = start[:, None, :] + s[None, :, None] * axis[:, None, :]
    outside = np.maximum(np.abs(sampled) - half[:, None, None], 0.0)
    brute = np.sqrt((outside**2).sum(axis=0)).min(axis=0)  # an upper bound, within 1/2000 of a step
    step = np.sqrt((axis**2).sum(axis=0)) / 2000
    assert (distance <= brute + 1e-12).all()
    assert (distance >= brute - step - 1e-12).all()


# --- inside/outside voxel sides ------------------------------------------------------------------


def test_sides_agree_with_contains_away_from_the_surface(mesh_files):
    union = mesh_files["union"]
    shape = MeshShape(load_mesh_body(union, 1.3, union, "mesh"), union, 1.3)
    mesh = shape.mesh
    points = np.random.default_rng(4).uniform(mesh.bounds[0] - 0.2, mesh.bounds[1] + 0.2, size=(4000, 3))
    sides = side(shape, 0.03, points.T)
    _, distance, _ = trimesh.proximity.closest_point(mesh, points)
    inside = shape.contains(points)
    far = sides != SIDE_NEAR
    assert (distance[sides == SIDE_NEAR] < 0.2).all()
    assert far.sum() > 2000 and (sides[far] == SIDE_INSIDE).sum() > 100
    np.testing.assert_array_equal(sides[far] == SIDE_INSIDE, inside[far])
    assert (sides[distance <= 0.03] == SIDE_NEAR).all()


# --- cases the rays settle without FCL ---------------------------------------------------------


def test_d_on_a_mesh_face_collides_with_cable_0_without_fcl(mesh_files, no_fcl):
    """Grid points exactly on the faces of a mesh cube: the cable touches the obstacle at D."""
    cube = Obstacle(name="cube", mesh=mesh_files["box"], pose=Pose(xyz=(0.0, 0.0, 0.5)))
    pulleys = [(-2.0, -2.0, 3.0), (2.0, -2.0, 3.0), (0.0, 2.5, 3.0)]
    on_faces = np.array([[0.5, 0.1, 0.5], [-0.5, -0.2, 0.3], [0.1, 0.5, 0.9], [0.2, -0.3, 1.0], [0.5, 0.5, 1.0]])
    scene = make_scene(make_mss(pulleys), [cube])
    result = collisions(scene, on_faces)
    assert (result.blocking_part == 0).all()


def test_cables_cutting_into_a_mesh_edge_need_no_fcl(mesh_files, monkeypatch):
    """Cable 0 runs vertically past the edge x = y = 0.5 of a mesh cube, with its axis at
    distance r (1 - depth) from the edge: cutting in by 35% or 60% of r is settled by the
    generator lines (no FCL; at a right-angle edge they need more than 29%), by 5% it goes to
    FCL; the verdicts equal the reference's."""
    r = 0.01
    cube = Obstacle(name="cube", mesh=mesh_files["box"], pose=Pose(xyz=(0.0, 0.0, 1.5)))
    asked = []
    original = ObstacleChecker.fcl_decide
    monkeypatch.setattr(ObstacleChecker, "fcl_decide", lambda self, part, rows: asked.append(len(rows)) or original(self, part, rows))
    for depth in (0.05, 0.35, 0.6):
        offset = 0.5 + r * (1 - depth) / math.sqrt(2.0)
        pulleys = [(offset, offset, 3.0), (-3.0, -3.0, 3.0), (-3.0, 3.0, 3.0)]
        scene = make_scene(make_mss(pulleys, platform_diameter=0.02), [cube])
        d = np.array([[offset, offset, 0.4]])
        result = collisions(scene, d)
        assert_same_fields(result, collisions_reference(scene, d))
        assert result.blocking_part.tolist() == [0]
        assert sum(asked) == (1 if depth < 0.29 else 0), depth
        asked.clear()


def test_a_pulley_inside_a_mesh_caps_every_point_at_its_cable(mesh_files):
    """Pulley 1 inside a mesh box: every D collides, cable 1 unless cable 0 or D inside."""
    box = Obstacle(name="box", mesh=mesh_files["box"], scale=0.4, pose=Pose(xyz=(3.0, 0.0, 3.0)))
    scene = make_scene(make_mss([(0.0, 0.0, 3.0), (3.0, 0.0, 3.0), (0.0, 3.0, 3.0)]), [box])
    points = np.vstack([np.random.default_rng(2).uniform((0.5, 0.5, 0.5), (3.0, 3.0, 2.0), size=(60, 3)),
                        [[3.0, 0.0, 2.9], [2.9, 0.1, 2.05], [3.3, 0.0, 3.0]]])  # inside; below; cable 0 through
    result = collisions(scene, points)
    assert_same_fields(result, collisions_reference(scene, points))
    assert (result.blocking_part <= 1).all() and result.blocked.all()
    assert result.blocking_part[-3] == 0 and result.blocking_part[-1] == 0


def random_prism(seed: int, radius: float):
    """(rng, a random triangle as shell_prisms takes them, its prism, the prism's convex hull), or
    None if the triangle is nearly degenerate."""
    from scipy.spatial import ConvexHull

    rng = np.random.default_rng(seed)
    triangle = rng.uniform(-1.0, 1.0, size=(1, 3, 3)) * rng.uniform(0.01, 1.0, size=3)[None, :, None]
    if np.linalg.norm(np.cross(triangle[0, 1] - triangle[0, 0], triangle[0, 2] - triangle[0, 0])) <= 1e-4:
        return None
    prism = shell_prisms(triangle, radius)
    return rng, triangle, prism, ConvexHull(prism.vertices)


def grown_triangle_points(triangle, radius, rng, count=400) -> np.ndarray:
    """Random points of the triangle grown by a ball of `radius`."""
    weights = rng.dirichlet(np.ones(3), size=count)
    offsets = rng.normal(size=(count, 3))
    offsets *= (radius * rng.uniform(0.0, 1.0, count) ** (1 / 3) / np.linalg.norm(offsets, axis=1))[:, None]
    return weights @ triangle[0] + offsets


def distance_to(triangle, points) -> np.ndarray:
    return trimesh.proximity.closest_point(trimesh.Trimesh(triangle[0], [[0, 1, 2]], process=False), points)[1]


@settings(deadline=None, max_examples=30)
@given(seed=st.integers(0, 2**31), radius=st.floats(0.005, 0.1))
def test_shell_prism_holds_triangle_grown_by_radius_and_stays_within_sqrt3_radius(seed, radius):
    drawn = random_prism(seed, radius)
    assume(drawn is not None)
    rng, triangle, prism, hull = drawn
    grown = grown_triangle_points(triangle, radius, rng)
    assert (grown @ hull.equations[:, :3].T + hull.equations[:, 3] <= 1e-12).all()
    assert distance_to(triangle, prism.vertices).max() <= math.sqrt(3.0) * radius * (1 + 1e-9)


@settings(deadline=None, max_examples=30)
@given(seed=st.integers(0, 2**31), radius=st.floats(0.005, 0.1))
def test_chamfered_prism_is_convex_holds_the_grown_triangle_and_stays_within_1_48_radius(seed, radius):
    drawn = random_prism(seed, radius)
    if drawn is None:
        return
    rng, triangle, prism, hull = drawn
    assert len(hull.vertices) == 24  # every vertex extreme: the soup is the convex hull
    centres = prism.vertices[prism.faces].mean(axis=1)
    assert np.abs(centres @ hull.equations[:, :3].T + hull.equations[:, 3]).min(axis=1).max() < 1e-12
    assert abs(prism.area - hull.area) < 1e-9 * max(1.0, hull.area)  # the faces tile the hull's surface
    grown = grown_triangle_points(triangle, radius, rng)
    assert (grown @ hull.equations[:, :3].T + hull.equations[:, 3] <= 1e-12).all()
    assert distance_to(triangle, prism.vertices).max() <= 1.48 * radius
