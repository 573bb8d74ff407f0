"""Collision of the MSS with obstacles: hand cases, fast vs reference, per-obstacle composition."""

import math

import numpy as np
import pytest
import trimesh
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from mss.collision import collisions, collisions_reference, obstacle_collisions
from mss.collision import combine_obstacle_parts
from mss.scene import Obstacle, Pose
from tests.helpers import assert_same_fields, make_mss, make_scene

R = 0.01  # cable radius of make_mss
FAR_PULLEYS = [(5.0, -5.0, 3.0), (5.0, 5.0, 3.0)]  # their cables stay far from the hand-case boxes


def both(scene, points):
    """Fast and reference results, after checking that they agree exactly."""
    fast = collisions(scene, points)
    assert_same_fields(fast, collisions_reference(scene, points))
    return fast


def face_box(kind, mesh_files, centre, extents, yaw=0.0, name="box"):
    """A box obstacle as a primitive or as the unit-box mesh scaled (cube extents only)."""
    pose = Pose(xyz=tuple(centre), rpy=(0.0, 0.0, yaw))
    if kind == "box":
        return Obstacle(name=name, box=tuple(extents), pose=pose)
    assert len(set(extents)) == 1, "the mesh stand-in is a cube"
    return Obstacle(name=name, mesh=mesh_files["box"], scale=extents[0], pose=pose)


# --- 1. hand cases ---------------------------------------------------------------------------


@pytest.mark.parametrize("kind", ["box", "mesh"])
def test_cable_through_beside_and_grazing_a_box(kind, mesh_files):
    """Cable 0 runs vertically from D = (0, 0, 1) to the pulley (0, 0, 3); a cube of 0.4 m
    centred at height 2 sits at lateral offset X: through (X = 0), missed (X = 0.6) and with
    its face at r - 2 mm and r + 2 mm from the cable axis."""
    mss = make_mss([(0.0, 0.0, 3.0), *FAR_PULLEYS])
    d = np.array([[0.0, 0.0, 1.0]])
    expected = {0.0: 0, 0.6: -1, 0.2 + R - 0.002: 0, 0.2 + R + 0.002: -1}
    for offset, part in expected.items():
        scene = make_scene(mss, [face_box(kind, mesh_files, (offset, 0.0, 2.0), (0.4, 0.4, 0.4), yaw=math.pi / 2)])
        result = both(scene, d)
        assert result.blocking_part.tolist() == [part], offset
        assert result.blocking_obstacle.tolist() == [0 if part == 0 else -1]
        assert result.blocked.tolist() == [[part == 0]]
        assert result.collision_free.tolist() == [part == -1]


def test_attribution_is_the_lowest_part_then_the_lowest_obstacle():
    """Cable 1 is blocked by obstacle 0 and cable 0 by obstacle 1: the first collision is cable 0
    with obstacle 1; with only obstacle 0 it is cable 1 with obstacle 0."""
    mss = make_mss([(0.0, 0.0, 3.0), (3.0, 0.0, 3.0), (0.0, -5.0, 3.0)])
    d = np.array([[1.5, 0.0, 1.0]])  # cable 0 passes (0.75, 0, 2), cable 1 passes (2.25, 0, 2)
    above_cable_1 = Obstacle(name="a", box=(0.3, 0.3, 0.3), pose=Pose(xyz=(2.25, 0.0, 2.0)))
    above_cable_0 = Obstacle(name="b", sphere={"radius": 0.15}, pose=Pose(xyz=(0.75, 0.0, 2.0)))
    result = both(make_scene(mss, [above_cable_1, above_cable_0]), d)
    assert result.blocked.tolist() == [[True, True]]
    assert (result.blocking_part[0], result.blocking_obstacle[0]) == (0, 1)
    result = both(make_scene(mss, [above_cable_1]), d)
    assert (result.blocking_part[0], result.blocking_obstacle[0]) == (1, 0)


@pytest.mark.parametrize("kind", ["box", "mesh"])
def test_platform_sphere_touches_a_box_below(kind, mesh_files):
    """D above the top face (z = 1) of a cube: at 20 mm the platform (radius 25 mm) touches it,
    at 30 mm nothing does; the cables rise away from the box."""
    mss = make_mss([(0.0, 0.0, 3.0), (2.0, 0.0, 3.0), (0.0, 2.0, 3.0)])
    scene = make_scene(mss, [face_box(kind, mesh_files, (0.0, 0.0, 0.5), (1.0, 1.0, 1.0))])
    points = np.array([[0.0, 0.0, 1.02], [0.0, 0.0, 1.03]])
    result = both(scene, points)
    platform = len(mss.pulleys)
    assert result.blocking_part.tolist() == [platform, -1]
    assert result.blocking_obstacle.tolist() == [0, -1]


def test_mss_wholly_inside_a_mesh_collides(mesh_files):
    """A mesh box holding D, the pulleys and the cables: no surface contact at all, still a
    collision (containment), attributed to cable 0. From a point outside, the cables cross the
    walls to the pulleys inside: also cable 0."""
    mss = make_mss([(-1.0, -1.0, 3.0), (1.0, -1.0, 3.0), (0.0, 1.0, 3.0)])
    room = Obstacle(name="room", mesh=mesh_files["box"], scale=8.0, pose=Pose(xyz=(0.0, 0.0, 1.0)))
    result = both(make_scene(mss, [room]), np.array([[0.0, 0.0, 1.5], [0.0, 0.0, 8.0]]))
    assert result.blocking_part.tolist() == [0, 0]
    assert result.blocked.tolist() == [[True], [True]]


def test_segment_along_a_big_mesh_face_is_caught(mesh_files):
    """A cable and a rod lying alongside the x = 0.5 face of a 1 m mesh cube, at y = -0.3 and
    z in [0.1, 0.65], inside the shell prism of one face triangle from end to end (no ray crosses
    anything): r - 2 mm collides, r + 2 mm does not. The platform is small and never touches."""
    cube = Obstacle(name="cube", mesh=mesh_files["box"], pose=Pose(xyz=(0.0, 0.0, 0.5)))
    high = [(3.0, -1.0, 3.0), (3.0, 1.0, 3.0)]
    for gap, part in ((-0.002, 0), (0.002, -1)):  # cable 0 from D up to a pulley beside the face
        x = 0.5 + 0.02 + gap
        mss = make_mss([(x, -0.3, 0.65), *high], cable_diameter=0.04, platform_diameter=0.01)
        assert both(make_scene(mss, [cube]), np.array([[x, -0.3, 0.1]])).blocking_part.tolist() == [part]
    for gap, part in ((-0.002, 4), (0.002, -1)):  # the rod (diameter 60 mm) hangs beside the face
        x = 0.5 + 0.03 + gap
        mss = make_mss([(3.0, 0.0, 3.0), *high], platform_diameter=0.01, coupling_diameter=0.06)
        assert both(make_scene(mss, [cube]), np.array([[x, -0.3, 0.5]])).blocking_part.tolist() == [part]


def test_coupling_rod_hits_a_table_below_only_when_it_has_a_diameter():
    """Table top at z = 0.8, D at z = 1.0, E = D - 0.35 m: the rod goes into the table."""
    table = Obstacle(name="table", box=(1.0, 1.0, 0.8), pose=Pose(xyz=(0.0, 0.0, 0.4)))
    pulleys = [(-1.0, -1.0, 3.0), (1.0, -1.0, 3.0), (0.0, 1.0, 3.0)]
    d = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.2]])
    with_rod = both(make_scene(make_mss(pulleys, coupling_diameter=0.04), [table]), d)
    assert with_rod.blocking_part.tolist() == [len(pulleys) + 1, -1]
    without_rod = both(make_scene(make_mss(pulleys), [table]), d)
    assert without_rod.collision_free.tolist() == [True, True]


@pytest.mark.parametrize("kind", ["box", "mesh"])
def test_pulley_inside_an_obstacle_blocks_its_cable_everywhere(kind, mesh_files):
    mss = make_mss([(0.0, 0.0, 3.0), (4.0, 0.0, 3.0), (0.0, 4.0, 3.0)])
    around_pulley = face_box(kind, mesh_files, (0.0, 0.0, 3.0), (0.3, 0.3, 0.3))
    points = np.random.default_rng(3).uniform((0.5, 0.5, 0.5), (3.0, 3.0, 2.0), size=(40, 3))
    result = both(make_scene(mss, [around_pulley]), points)
    assert (result.blocking_part == 0).all() and (result.blocking_obstacle == 0).all()


def test_no_points_and_no_obstacles():
    mss = make_mss([(0.0, 0.0, 3.0), *FAR_PULLEYS])
    empty = both(make_scene(mss, [Obstacle(name="b", box=(1.0, 1.0, 1.0))]), np.zeros((0, 3)))
    assert empty.blocked.shape == (0, 1)
    free = both(make_scene(mss, []), np.array([[0.0, 0.0, 1.0]]))
    assert free.collision_free.tolist() == [True] and free.blocked.shape == (1, 0)
    assert free.blocking_part.tolist() == [-1]
    with pytest.raises(ValueError):
        collisions(make_scene(mss, []), np.zeros((2, 2)))


# --- 2. fast vs reference on random scenes ---------------------------------------------------

KINDS = ("box", "cylinder", "sphere", "mesh-box", "mesh-ico", "mesh-union")


def random_obstacle(draw, index, mesh_files) -> Obstacle:
    kind = draw(st.sampled_from(KINDS))
    size = draw(st.floats(0.3, 1.4))
    centre = (draw(st.floats(0.5, 3.5)), draw(st.floats(0.5, 3.5)), draw(st.floats(0.3, 2.0)))
    rpy = tuple(draw(st.floats(-math.pi, math.pi)) for _ in range(3))
    pose = Pose(xyz=centre, rpy=rpy)
    name = f"o{index}"
    if kind == "box":
        return Obstacle(name=name, box=(size, draw(st.floats(0.2, 1.4)), draw(st.floats(0.2, 1.4))), pose=pose)
    if kind == "cylinder":
        return Obstacle(name=name, cylinder={"radius": size / 2, "length": draw(st.floats(0.2, 1.6))}, pose=pose)
    if kind == "sphere":
        return Obstacle(name=name, sphere={"radius": size / 2}, pose=pose)
    return Obstacle(name=name, mesh=mesh_files[kind.removeprefix("mesh-")], scale=size, pose=pose)


@st.composite
def random_scene_and_points(draw, mesh_files):
    count = draw(st.integers(3, 5))
    pulleys = []
    for k in range(count):  # around the area, up high
        angle = 2 * math.pi * k / count + draw(st.floats(-0.3, 0.3))
        pulleys.append((2.0 + 3.0 * math.cos(angle), 2.0 + 3.0 * math.sin(angle), draw(st.floats(3.0, 4.0))))
    cable_d = draw(st.floats(0.01, 0.04))
    platform_d = draw(st.floats(cable_d, 0.1))
    coupling_d = draw(st.one_of(st.none(), st.floats(0.02, 0.06)))
    mss = make_mss(pulleys, cable_diameter=cable_d, platform_diameter=platform_d, coupling_offset=draw(st.floats(0.2, 0.5)), coupling_diameter=coupling_d)
    obstacles = [random_obstacle(draw, j, mesh_files) for j in range(draw(st.integers(1, 3)))]
    rng = np.random.default_rng(draw(st.integers(0, 2**31)))
    points = [rng.uniform((0.0, 0.0, 0.2), (4.0, 4.0, 2.8), size=(150, 3))]
    points.append(np.array([o.pose.xyz for o in obstacles]))  # inside each obstacle: collides
    for obstacle in obstacles:  # off the surface by about a cable or platform radius
        surface, face = trimesh.sample.sample_surface(obstacle.world_mesh(), 20, seed=int(rng.integers(2**31)))
        normal = obstacle.world_mesh().face_normals[face]
        radius = rng.choice([cable_d, platform_d], size=len(face)) / 2
        points.append(surface + normal * (radius + rng.uniform(-0.01, 0.01, len(face)))[:, None])
    return make_scene(mss, obstacles), np.vstack(points)


def resized(scene, change):
    """The scene with cable, platform and rod diameters changed by `change` [m]."""
    mss = scene.mss
    update = {"cable_diameter": mss.cable_diameter + change, "platform_diameter": mss.platform_diameter + change}
    if mss.coupling_diameter is not None:
        update["coupling_diameter"] = mss.coupling_diameter + change
    return scene.model_copy(update={"mss": mss.model_copy(update=update)})


@settings(deadline=None, max_examples=150, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(data=st.data())
def test_fast_agrees_with_reference_away_from_contact_boundaries(data, mesh_files):
    """On points whose reference result does not change when every radius shrinks or grows by
    1 mm (farther than 1 mm from a contact boundary), the fast result equals the reference."""
    scene, points = data.draw(random_scene_and_points(mesh_files))
    reference = collisions_reference(scene, points)
    shrunk = collisions_reference(resized(scene, -0.002), points)
    grown = collisions_reference(resized(scene, +0.002), points)
    robust = np.ones(len(points), dtype=bool)
    for result in (shrunk, grown):
        robust &= (result.blocked == reference.blocked).all(axis=1)
        robust &= result.blocking_part == reference.blocking_part
        robust &= result.blocking_obstacle == reference.blocking_obstacle
    free = robust & reference.collision_free
    assume(free.sum() >= 5)
    assert (robust & ~reference.collision_free).sum() >= 1
    fast = collisions(scene, points)
    for name in fast._fields:
        np.testing.assert_array_equal(getattr(fast, name)[robust], getattr(reference, name)[robust], err_msg=name)


# --- 3. per-obstacle composition -------------------------------------------------------------


def test_collisions_combine_obstacle_collisions_and_a_move_changes_one_column(mesh_files):
    mss = make_mss([(-0.5, -0.5, 3.5), (6.0, -0.5, 3.5), (6.0, 5.5, 3.5), (-0.5, 5.5, 3.5)], coupling_diameter=0.04)
    obstacles = [
        Obstacle(name="table", box=(1.2, 0.8, 0.9), pose=Pose(xyz=(1.0, 4.2, 0.45), rpy=(0.0, 0.0, 0.3))),
        Obstacle(name="satellite", mesh=mesh_files["union"], scale=1.5, pose=Pose(xyz=(3.0, 2.5, 1.0))),
        Obstacle(name="pillar", cylinder={"radius": 0.25, "length": 1.2}, pose=Pose(xyz=(1.2, 2.5, 0.6))),
    ]
    scene = make_scene(mss, obstacles)
    points = np.random.default_rng(7).uniform((0.0, 0.0, 0.5), (5.5, 5.0, 3.0), size=(3000, 3))
    columns = np.stack([obstacle_collisions(o, mss, points) for o in obstacles], axis=1)
    combined, result = combine_obstacle_parts(columns), collisions(scene, points)
    for name in result._fields:
        np.testing.assert_array_equal(getattr(result, name), getattr(combined, name))
    assert result.blocked.any(axis=0).all()  # every obstacle blocks something

    moved = scene.with_obstacle_pose("satellite", (2.0, 1.5, 1.2), (0.0, 0.4, 1.0))
    after = collisions(moved, points)
    np.testing.assert_array_equal(after.blocked[:, [0, 2]], result.blocked[:, [0, 2]])
    np.testing.assert_array_equal(after.blocked[:, 1], obstacle_collisions(moved.obstacles[1], mss, points) >= 0)
    assert (after.blocked[:, 1] != result.blocked[:, 1]).any()


# --- the conservative structures of the mesh path (the shell prisms: test_collision_fast.py) ----


@pytest.mark.parametrize("name", ["ico", "union"])
def test_near_mask_holds_every_point_within_its_distance(name, mesh_files):
    from mss.collision.mesh_structures import near_grid
    from mss.meshes import load_mesh

    mesh = load_mesh(mesh_files[name], 1.3, mesh_files[name], "mesh")
    distance = 0.03
    origin, pitch, grid = near_grid(np.asarray(mesh.triangles), distance)
    rng = np.random.default_rng(5)
    surface, face = trimesh.sample.sample_surface(mesh, 3000, seed=5)
    points = surface + rng.normal(size=(3000, 3)) * 0.03
    _, exact, _ = trimesh.proximity.closest_point(mesh, points)
    index = np.floor((points - origin) / pitch).astype(int)
    inside = np.all((index >= 0) & (index < grid.shape), axis=1)
    near = np.zeros(len(points), dtype=bool)
    near[inside] = grid[tuple(index[inside].T)]
    assert near[exact <= distance].all()
    assert (exact <= distance).sum() > 500 and not near[exact > 4 * distance].any()
