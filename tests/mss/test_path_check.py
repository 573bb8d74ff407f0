"""The continuous path check: moves that sampling passes but the motion fails, soundness against
dense sampling, the tension certificate and the CSV file (the command: tests/layout_opt/test_check_path_command.py)."""

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from mss.collision import collisions_reference
from mss.errors import MssError
from mss.evaluate import check_points
from mss.kinematics import cable_geometry
from mss.force_certificate import force_radii
from mss.path_check import check_path, check_path_reference, move_problems
from mss.path_proofs import cleared_moves
from mss.path_file import PathFileError, plain_rows, read_path_csv, rows_one_by_one
from mss.scene import Cylinder, Obstacle, Pose, Sphere
from mss.tension import tension_margin
from mss.collision import fcl_obstacle, inside_surface
from tests.helpers import D1, D2, PATH_PULLEYS, POLE, path_scene, write_file


def test_a_cable_sweeping_through_a_thin_pole_between_feasible_samples_is_caught():
    scene = path_scene([POLE])
    samples = check_points(scene, np.array([D1, D2]))
    assert samples.feasible.all()  # the pointwise check passes both rows of the path
    result = check_path(scene, np.array([D1, D2]))
    assert not result.feasible
    problem = result.first_problem
    assert (problem.move, problem.cause, problem.part, problem.obstacle) == (0, "cable", 0, "pole")
    # the same path, resampled every 10 cm, does hit the pole: the check is right
    dense = D1 + np.linspace(0.0, 1.0, 15)[:, None] * (D2 - D1)
    assert not collisions_reference(scene, dense).collision_free.all()


def test_a_clear_path_is_feasible_and_dense_sampling_agrees():
    scene = path_scene([POLE])
    path = np.array([[1.0, 1.0, 1.0], [3.0, 1.0, 1.5], [3.0, 3.0, 2.0]])
    result = check_path(scene, path)
    assert result.feasible and result.moves == 2 and result.problems == ()
    assert result.length == pytest.approx(2.0 * np.sqrt(4.25))
    dense = np.vstack([a + np.linspace(0, 1, 200)[:, None] * (b - a) for a, b in zip(path[:-1], path[1:])])
    assert check_points(scene, dense).feasible.all()


def test_random_moves_agree_with_dense_sampling():
    """Feasible by the check -> every dense sample feasible; a dense sample that fails -> infeasible."""
    box = Obstacle(name="crate", box=(0.6, 0.5, 0.8), pose=Pose(xyz=(2.2, 2.0, 0.9), rpy=(0.0, 0.0, 0.4)))
    scene = path_scene([POLE, box])
    rng = np.random.default_rng(3)
    verdicts = {True: 0, False: 0}
    for _ in range(60):
        move = rng.uniform((0.4, 0.4, 0.6), (3.6, 3.6, 2.8), size=(2, 3))
        feasible = check_path(scene, move).feasible
        dense = move[0] + np.linspace(0, 1, 400)[:, None] * (move[1] - move[0])
        samples_ok = check_points(scene, dense).feasible.all()
        if feasible:
            assert samples_ok, move
        if not samples_ok:
            assert not feasible, move
        verdicts[feasible] += 1
    assert verdicts[True] >= 5 and verdicts[False] >= 5


def test_a_move_out_of_the_force_feasible_workspace_names_the_cable_and_the_place():
    scene = path_scene([])
    start, end = np.array([2.0, 2.0, 1.0]), np.array([0.05, 2.0, 1.0])
    result = check_path(scene, np.array([start, end]))
    problem = result.first_problem
    assert problem.cause == "tension" and 0 <= problem.part < 4 and "tension limit" in problem.detail
    direction = (end - start) / np.linalg.norm(end - start)
    margins = _margins(scene, start + np.array([problem.at - 1e-5, problem.at + 1e-5])[:, None] * direction)
    assert margins[0] >= -1e-9 > margins[1]  # the crossing is located to ~1e-6 m


def _margins(scene, points):
    cables = cable_geometry(scene.mss.pulley_positions, points)
    return tension_margin(cables.directions, scene.mss.tension_limits, scene.mss.suspension_force_range).margin


def test_the_certified_radius_keeps_the_margin_non_negative():
    scene = path_scene([])
    rng = np.random.default_rng(11)
    centres = rng.uniform((0.5, 0.5, 0.5), (3.5, 3.5, 2.5), size=(300, 3))
    radii = force_radii(scene.mss, centres)
    radius = radii.feasible_radius
    assert (radius > 0).sum() > 100 and (radius[radii.margin < 0] == 0).all()
    keep = radius > 0
    directions = rng.normal(size=(keep.sum(), 20, 3))
    directions /= np.linalg.norm(directions, axis=2, keepdims=True)
    shells = centres[keep, None, :] + radius[keep, None, None] * directions  # on the certified sphere
    assert (_margins(scene, shells.reshape(-1, 3)) >= -1e-9).all()


def test_the_coupling_rod_sweeping_through_a_low_bar_is_caught():
    # D moves along y at z = 1.2; the rod hangs 0.3 m down to E; a bar along x at z = 1.0 in between
    bar = Obstacle(name="bar", cylinder=Cylinder(radius=0.01, length=0.6), pose=Pose(xyz=(2.0, 2.0, 1.0), rpy=(0.0, np.pi / 2, 0.0)))
    scene = path_scene([bar], coupling_diameter=0.03)
    path = np.array([[2.0, 1.8, 1.2], [2.0, 2.2, 1.2]])
    assert check_points(scene, path).feasible.all()
    result = check_path(scene, path)
    assert [(p.cause, p.obstacle) for p in result.problems] == [("rod", "bar")]
    assert check_path(path_scene([bar]), path).feasible  # without the rod nothing touches the bar


def test_a_cable_too_short_between_samples_is_caught():
    scene = path_scene([], cable_length_limits=(0.9, 10.0))
    path = np.array([[0.6, 0.0, 2.3], [0.0, 0.6, 2.3]])  # ends 0.92 m from p1, the middle 0.82 m
    assert check_points(scene, path).kinematic_ok.all()
    result = check_path(scene, path)
    problem = result.first_problem
    assert (problem.cause, problem.part) == ("cable_length", 0)
    assert problem.at == pytest.approx(np.linalg.norm(path[1] - path[0]) / 2)


def test_starting_inside_a_mesh_obstacle_is_reported(tmp_path):
    block = trimesh.creation.box(extents=(0.4, 0.4, 0.4))
    block.export(tmp_path / "block.stl")
    scene = path_scene([Obstacle(name="block", mesh=tmp_path / "block.stl", pose=Pose(xyz=(2.0, 2.0, 1.0)))])
    result = check_path(scene, np.array([[2.0, 2.0, 1.0], [2.0, 2.0, 1.5]]))
    assert result.first_problem.cause == "inside" and result.first_problem.obstacle == "block"


@pytest.mark.parametrize(
    "text, expected",
    [
        ("x,y\n1,2\n3,4\n", "missing column 'z'"),
        ("x,y,z,w\n1,2,3,4\n", "unknown column 'w'"),
        ("x,y,z\n1,2,3\n", "1 position row(s)"),
        ("x,y,z\n1,2,3\n1,nan,3\n", "line 3, column 'y': nan is not finite"),
        ("x,y,z\n1,2,3\n1,two,3\n", "line 3, column 'y': 'two' is not a number"),
        ("x,y,z\n1,2,3\n1,2\n", "line 3: 2 fields"),
        ("t,x,y,z\n0,1,2,3\n0,1,2,4\n", "line 3, column 't'"),
        ("", "file is empty"),
    ],
)
def test_bad_path_files_are_refused_naming_file_and_line(tmp_path, text, expected):
    path = write_file(tmp_path / "path.csv", text)
    with pytest.raises(PathFileError) as error:
        read_path_csv(path)
    assert isinstance(error.value, MssError) and expected in str(error.value) and str(path) in str(error.value)


def test_a_path_file_with_times_and_spaces_is_read(tmp_path):
    path = write_file(tmp_path / "path.csv", " t , X ,y,z\n0, 1.0 ,2,3\n\n0.5,1,2,3.5\n")
    read = read_path_csv(path)
    np.testing.assert_array_equal(read.points, [[1, 2, 3], [1, 2, 3.5]])
    np.testing.assert_array_equal(read.times, [0, 0.5])
    np.testing.assert_array_equal(read.lines, [2, 4])


@settings(deadline=None, max_examples=60)
@given(
    order=st.permutations(["x", "y", "z", "t"]),
    with_t=st.booleans(),
    values=st.lists(st.lists(st.floats(-1e3, 1e3, allow_nan=False), min_size=4, max_size=4), min_size=1, max_size=8),
    style=st.sampled_from(["{:.6f}", "{!r}", " {:g} ", "{:e}"]),
    damage=st.sampled_from([None, "blank", "nan", "word", "short", "quoted", "backwards"]),
)
def test_plain_path_files_read_at_once_equal_the_row_by_row_reader(tmp_path_factory, order, with_t, values, style, damage):
    """numpy's reading of a plain file gives the row-by-row reader's result; any other file (or
    a damaged one) is left to it (None), so its refusals are unchanged."""
    columns = [c for c in order if with_t or c != "t"]
    rows = [[style.format(v) for v in row[: len(columns)]] for row in values]
    if "t" in columns:  # increasing times
        for k, row in enumerate(rows):
            row[columns.index("t")] = str(float(k))
    lines = [",".join(columns)] + [",".join(row) for row in rows]
    if damage == "blank":
        lines.insert(2, "  ")
    elif damage in ("nan", "word", "short", "quoted") and len(lines) > 1:
        fields = lines[-1].split(",")
        fields[-1] = {"nan": "nan", "word": "two", "short": fields[-1], "quoted": '"1.0"'}[damage]
        lines[-1] = ",".join(fields[:-1] if damage == "short" else fields)
    elif damage == "backwards" and "t" in columns and len(rows) > 1:
        lines[-1] = lines[-2]
    text = "\n".join(lines) + "\n"
    path = tmp_path_factory.mktemp("plain") / "path.csv"
    path.write_text(text)
    plain = plain_rows(text)
    try:
        expected = rows_one_by_one(path, text)
    except PathFileError:
        assert plain is None
        return
    if plain is not None:
        np.testing.assert_array_equal(plain.points, expected.points)
        np.testing.assert_array_equal(plain.lines, expected.lines)
        assert (plain.times is None) == (expected.times is None)
        if plain.times is not None:
            np.testing.assert_array_equal(plain.times, expected.times)
    else:
        assert damage in ("blank", "quoted") or len(values) < 2

# --- the fast path against the per-move reference ----------------------------------------------


@pytest.fixture(scope="module")
def path_obstacles(mesh_files):
    """Obstacles to place at random: the pole, a box, a ball and two meshes (read once here)."""
    shapes = [
        POLE,
        Obstacle(name="crate", box=(0.6, 0.5, 0.8)),
        Obstacle(name="ball", sphere=Sphere(radius=0.2)),
        Obstacle(name="mesh_l", mesh=mesh_files["union"]),
        Obstacle(name="mesh_ico", mesh=mesh_files["ico"]),
    ]
    for shape in shapes:
        if shape.mesh is not None:
            shape.mesh_body  # noqa: B018 (read the file once, shared by every copy)
    return shapes


@settings(deadline=None, max_examples=60)
@given(seed=st.integers(0, 2**31), rows=st.integers(2, 12), rod=st.booleans(), limits=st.booleans(), near=st.booleans())
def test_the_fast_path_gives_the_reference_verdict_and_clears_no_infeasible_move(path_obstacles, seed, rows, rod, limits, near):
    """Random obstacles and paths (short and long moves, standing still, rows on the same spot):
    `check_path` equals `check_path_reference` (verdict, first failing move, its problems), and
    every move the batched proofs clear is feasible by the per-move check."""
    rng = np.random.default_rng(seed)
    chosen = rng.choice(len(path_obstacles), size=rng.integers(1, 4), replace=False)
    obstacles = [
        path_obstacles[k].model_copy(update={"pose": Pose(xyz=tuple(rng.uniform((0.8, 0.8, 0.4), (3.2, 3.2, 1.6))), rpy=tuple(rng.uniform(-0.5, 0.5, 3)))})
        for k in chosen
    ]
    settings_ = ({"coupling_diameter": 0.03} if rod else {}) | ({"cable_length_limits": (0.6, 4.5)} if limits else {})
    scene = path_scene(obstacles, **settings_)
    steps = rng.choice([0.0, 0.004, 0.02, 0.05, 0.6], size=rows - 1, p=[0.05, 0.1, 0.4, 0.4, 0.05])
    anchor = np.array(obstacles[0].pose.xyz)
    if near:  # start beside an obstacle and walk towards it: some move crosses into it part-way
        direction = rng.normal(size=3)
        path = [anchor + rng.uniform(0.3, 0.8) * direction / np.linalg.norm(direction)]
    else:
        path = [rng.uniform((0.4, 0.4, 0.6), (3.6, 3.6, 2.8))]
    for step in steps:
        direction = rng.normal(size=3) + (4 * (anchor - path[-1]) / np.linalg.norm(anchor - path[-1]) if near else 0)
        path.append(np.clip(path[-1] + step * direction / np.linalg.norm(direction), (0.1, 0.1, 0.2), (3.9, 3.9, 2.9)))
    path = np.array(path)
    assert check_path(scene, path) == check_path_reference(scene, path)
    cleared = cleared_moves(scene, path[:-1], path[1:])
    objects = [(o, fcl_obstacle(o)) for o in scene.obstacles]
    for k in np.flatnonzero(cleared):
        inside = {o.name: tuple(inside_surface(o, path[k:k + 2])) for o in scene.obstacles}
        assert move_problems(scene, objects, path[k], path[k + 1], int(k), inside) == [], (k, path[k:k + 2])


def test_the_batched_proofs_clear_most_clear_moves_and_not_the_pole_move():
    """The proofs are not vacuous: a clear loop is cleared whole, the move through the pole is not."""
    scene = path_scene([POLE])
    turn = np.linspace(0.0, 2 * np.pi, 400)
    loop = np.c_[2.0 + 0.8 * np.cos(turn), 2.0 + 0.8 * np.sin(turn), np.full(400, 2.2)]
    assert cleared_moves(scene, loop[:-1], loop[1:]).all()
    assert not cleared_moves(scene, D1[None], D2[None])[0]


def test_an_obstacle_touching_a_pulley_fails_every_move_in_both_paths():
    """A bead 3 mm behind pulley p1 (cable radius 5 mm), on the cable's line: every sweep of cable
    p1 touches it, though no flat-ended cable of the point check reaches past its pulley."""
    path = np.array([[2.0, 2.0, 1.5], [2.01, 2.0, 1.5], [2.02, 2.0, 1.5]])
    pulley = np.array(PATH_PULLEYS[0])
    behind = (pulley - path[0]) / np.linalg.norm(pulley - path[0])
    bead = Obstacle(name="bead", sphere=Sphere(radius=0.002), pose=Pose(xyz=tuple(pulley + 0.005 * behind)))
    scene = path_scene([bead])
    result = check_path(scene, path)
    assert result == check_path_reference(scene, path)
    assert (result.first_problem.move, result.first_problem.cause, result.first_problem.obstacle) == (0, "cable", "bead")


def test_chunks_by_moves_and_by_length_give_the_reference_result(monkeypatch):
    """A path of short and long moves through the pole, cut into chunks of at most 3 moves and
    0.3 m (a longer move: a chunk of its own): the first infeasible move and its problems are the
    reference's, and a feasible prefix stays feasible."""
    import mss.path_check

    monkeypatch.setattr(mss.path_check, "CHUNK_MOVES", 3)
    monkeypatch.setattr(mss.path_check, "CHUNK_METRES", 0.3)
    scene = path_scene([POLE])
    lead_in = np.linspace((2.6, 1.0, 1.2), D1, 6)
    path = np.vstack([lead_in, D2, D2 + (0.0, 0.5, 0.0)])
    result = check_path(scene, path)
    assert result == check_path_reference(scene, path)
    assert (result.first_problem.move, result.first_problem.obstacle) == (5, "pole")
    assert check_path(scene, lead_in) == check_path_reference(scene, lead_in) and check_path(scene, lead_in).feasible
