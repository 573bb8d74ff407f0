"""Invariants of the evaluator as property tests: what physics says must hold for any layout."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from mss.evaluate import evaluate
from mss.scene import Cylinder, Obstacle, Pose, Scene, Sphere
from tests.helpers import make_mss, make_scene

# Dyadic coordinates (multiples of 1/8 m) keep every grid point and offset exact in binary, so
# translated and mirrored scenes see bit-identical relative geometry.
eighths = st.integers(-8, 8).map(lambda k: k / 8)
SPACING = (0.25, 0.25, 0.125)
BOX = ((0.0, 0.0, 0.5), (4.0, 4.0, 2.75))


def _obstacle(kind: str, index: int, x: float, y: float, yaw: float, size: float) -> Obstacle:
    pose = Pose(xyz=(x, y, size), rpy=(0.0, 0.0, yaw))
    name = f"o{index}"
    if kind == "box":
        return Obstacle(name=name, box=(size, size / 2, 2 * size), pose=pose)
    if kind == "cylinder":
        return Obstacle(name=name, cylinder=Cylinder(radius=size / 2, length=2 * size), pose=pose)
    return Obstacle(name=name, sphere=Sphere(radius=size), pose=pose)


obstacles = st.lists(
    st.tuples(st.sampled_from(["box", "cylinder", "sphere"]), st.integers(4, 28).map(lambda k: k / 8),
              st.integers(4, 28).map(lambda k: k / 8), st.sampled_from([0.0, 0.5, -1.0]), st.sampled_from([0.25, 0.5, 0.75])),
    min_size=1, max_size=3,
)


def scene(obstacle_specs, pulleys=None, f_max=800.0, shift=(0.0, 0.0, 0.0)) -> Scene:
    shift = np.array(shift)
    pulleys = pulleys or [(-0.5, -0.5, 3.5), (4.5, -0.5, 3.5), (4.5, 4.5, 3.5), (-0.5, 4.5, 3.5)]
    mss = make_mss([np.array(p) + shift for p in pulleys], tension_limits=(50.0, f_max))
    placed = [_obstacle(kind, i, x + shift[0], y + shift[1], yaw, size) for i, (kind, x, y, yaw, size) in enumerate(obstacle_specs)]
    placed = [o.model_copy(update={"pose": Pose(xyz=(o.pose.xyz[0], o.pose.xyz[1], o.pose.xyz[2] + shift[2]), rpy=o.pose.rpy)}) for o in placed]
    return make_scene(mss, placed, low=np.array(BOX[0]) + shift, high=np.array(BOX[1]) + shift, spacing=SPACING, name="invariants")


@settings(max_examples=30, deadline=None)
@given(obstacles, eighths, eighths, eighths)
def test_translating_the_scene_translates_the_maps(specs, dx, dy, dz):
    here, there = evaluate(scene(specs)), evaluate(scene(specs, shift=(dx, dy, dz)))
    np.testing.assert_allclose(there.points, here.points + [dx, dy, dz])
    np.testing.assert_array_equal(there.collision_free, here.collision_free)
    np.testing.assert_array_equal(there.force_feasible, here.force_feasible)
    np.testing.assert_allclose(there.tension_margin, here.tension_margin, atol=1e-6)


@settings(max_examples=30, deadline=None)
@given(obstacles, st.permutations(range(4)))
def test_permuting_the_pulleys_changes_nothing(specs, order):
    pulleys = [(-0.5, -0.5, 3.5), (4.5, -0.5, 3.6), (4.5, 4.5, 3.4), (-0.5, 4.5, 3.5)]
    first = evaluate(scene(specs, pulleys))
    second = evaluate(scene(specs, [pulleys[i] for i in order]))
    np.testing.assert_array_equal(second.collision_free, first.collision_free)
    np.testing.assert_array_equal(second.force_feasible, first.force_feasible)
    np.testing.assert_allclose(second.tension_margin, first.tension_margin, atol=1e-6)
    np.testing.assert_array_equal(second.collision.blocked, first.collision.blocked)


@settings(max_examples=30, deadline=None)
@given(obstacles)
def test_mirroring_about_the_symmetry_plane_mirrors_the_maps(specs):
    """The pulleys and the box are symmetric about x = 2 m; mirror the obstacles about it."""
    mirrored = [(kind, 4.0 - x, y, -yaw, size) for kind, x, y, yaw, size in specs]
    first, second = evaluate(scene(specs)), evaluate(scene(mirrored))
    shape = first.grid.shape
    for name in ("collision_free", "force_feasible"):
        flipped = getattr(second, name).reshape(shape)[::-1].ravel()
        np.testing.assert_array_equal(flipped, getattr(first, name), err_msg=name)


@settings(max_examples=30, deadline=None)
@given(obstacles, obstacles)
def test_adding_an_obstacle_never_adds_feasible_points(specs, extra):
    before = evaluate(scene(specs))
    after = evaluate(scene(specs + extra))
    assert not (after.feasible & ~before.feasible).any()
    assert not (after.collision_free & ~before.collision_free).any()


@settings(max_examples=30, deadline=None)
@given(st.floats(300.0, 2000.0), st.floats(1.0, 500.0))
def test_raising_f_max_never_removes_force_feasible_points(f_max, more):
    low, high = evaluate(scene([], f_max=f_max)), evaluate(scene([], f_max=f_max + more))
    assert not (low.force_feasible & ~high.force_feasible).any()
    assert (high.tension_margin >= low.tension_margin - 1e-9).all()
