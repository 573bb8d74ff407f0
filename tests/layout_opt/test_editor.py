"""The editor's server side through viser's Python API: fields and drags move the layout and the
volume is `evaluate`'s, edits coalesce to the last, save/reload, journal constraint names, probe."""

import copy
import math
import os
import re
import signal
import subprocess
import sys
import threading
import time
import urllib.request

import numpy as np
import pytest
import trimesh
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from layout_opt.cli import main
from layout_opt.editor import Editor
from layout_opt.editor.drawing import box_edges, quaternion_yaw, split_by_label, yaw_quaternion
from layout_opt.editor.session import Coalescer
from layout_opt.experiment import load_experiment
from layout_opt.run_dir import open_run
from mss.evaluate import check_points, evaluate
from mss.scene import load_scene
from tests.layout_opt.conftest import MOVING_EXPERIMENT, SMALL_EXPERIMENT, write_experiment
from tests.helpers import write_scene

# block: 1.0 x 0.8 x 1.6 m mesh; table: box. Constraints each layout below breaks one of.
EXPERIMENT = {
    "scene": "scene.yaml",
    "search": {"obstacles": {"block": {"x": [1.0, 4.5], "y": [1.0, 4.0], "yaw": [-3.1416, 3.1416]}}},
    "constraints": {
        "floor": {"min": [0.0, 0.0], "max": [5.5, 5.0]},
        "clearance": 0.2,
        "keep_out": [{"min": [4.5, 0.0, 0.0], "max": [5.5, 1.0, 2.0]}],
        "required_feasible": [{"obstacle": "block", "offset": [-0.8, 0.0, 2.2]}, [1.6, 1.6, 1.2]],
    },
}


@pytest.fixture(scope="module")
def editor(tmp_path_factory):
    folder = tmp_path_factory.mktemp("editor")
    path = write_experiment(folder, copy.deepcopy(EXPERIMENT))
    experiment, scene = load_experiment(path)
    editor = Editor(scene, experiment, port=0, original=folder / "scene.yaml")
    editor.session.wait_idle()
    yield editor
    editor.close()


def set_obstacle(editor, name, **values):
    """Type values into the obstacle's number fields, as a user does (yaw in degrees)."""
    for axis, value in values.items():
        editor.panel.obstacle_fields[name][axis].value = value
    return editor.session.wait_idle()


def test_number_fields_move_the_obstacle_and_the_volume_is_evaluates(editor):
    update = set_obstacle(editor, "block", x=2.25, y=2.0, yaw=30.0)
    pose = update.scene.obstacle("block").pose
    assert pose.xyz == (2.25, 2.0, 0.0) and pose.rpy[2] == pytest.approx(math.radians(30.0))
    moved = editor.session.original.with_obstacle_pose("block", (2.25, 2.0, 0.0), (0.0, 0.0, math.radians(30.0)))
    assert update.scene == moved
    expected = evaluate(moved).volumes
    assert update.maps.volumes == expected
    assert f"feasible volume: {expected['feasible']:.3f} m^3" in editor.panel.volumes.content
    gizmo = editor.drawing.obstacle_gizmos["block"]
    np.testing.assert_allclose(gizmo.position, (2.25, 2.0, 0.0))
    np.testing.assert_allclose(abs(gizmo.wxyz[3]), math.sin(math.radians(15.0)))
    first = update.maps.volumes["feasible"]
    update = set_obstacle(editor, "block", x=3.5)
    assert update.maps.volumes == evaluate(moved.with_obstacle_pose("block", (3.5, 2.0, 0.0), pose.rpy)).volumes
    assert update.maps.volumes["feasible"] != first


def test_a_drag_moves_the_layout_and_the_fields_follow(editor):
    editor._dragged_obstacle("block", 2.75, 2.25, math.radians(-45.0))
    update = editor.session.wait_idle()
    fields = editor.panel.obstacle_fields["block"]
    assert (fields["x"].value, fields["y"].value) == (2.75, 2.25)
    assert fields["yaw"].value == pytest.approx(-45.0)
    assert update.maps.volumes == evaluate(update.scene).volumes
    editor._dragged_pulley("p1", (-0.4, -0.6, 3.4))
    update = editor.session.wait_idle()
    assert update.scene.mss.pulleys[0].position == (-0.4, -0.6, 3.4)
    assert [editor.panel.pulley_fields["p1"][a].value for a in "xyz"] == [-0.4, -0.6, 3.4]
    assert update.maps.volumes == evaluate(update.scene).volumes
    editor.panel.pulley_fields["p1"]["z"].value = 3.5
    assert editor.session.wait_idle().scene.mss.pulleys[0].position == (-0.4, -0.6, 3.5)
    np.testing.assert_allclose(editor.drawing.pulley_gizmos["p1"].position, (-0.4, -0.6, 3.5))


def test_edits_faster_than_evaluations_coalesce_and_the_last_is_shown():
    worked, release = [], threading.Event()

    def work(item, requested_at):
        release.wait(5)
        worked.append(item)

    coalescer = Coalescer(work)
    for item in range(50):
        coalescer.submit(item)
        if item == 0:
            time.sleep(0.05)  # the worker picks up item 0 and blocks
    release.set()
    assert coalescer.wait_idle(10)
    coalescer.close()
    assert worked == [0, 49]
    assert coalescer.dropped == 48


def test_many_field_edits_end_on_the_last_pose(editor):
    for x in np.linspace(1.5, 3.5, 12):
        editor.panel.obstacle_fields["block"]["x"].value = float(x)
    update = editor.session.wait_idle()
    assert update.scene.obstacle("block").pose.xyz[0] == 3.5
    assert update.maps.volumes == evaluate(update.scene).volumes
    assert re.search(r"update latency: median \d+ ms over \d+ updates", editor.panel.latency.content)


@pytest.mark.parametrize("pose, status", [
    ((3.0, 3.0, 0.0), "ok"),
    ((0.2, 2.5, 0.0), "rejected:floor"),
    ((5.0, 0.9, 0.0), "rejected:keep_out"),
    ((1.4, 3.9, 0.0), "rejected:clearance"),
    ((1.5, 1.0, 0.0), "infeasible:required_feasible"),
])
def test_constraints_are_named_as_the_journal_names_them(editor, pose, status):
    x, y, yaw = pose
    update = set_obstacle(editor, "block", x=x, y=y, yaw=yaw)
    assert update.status.name == status
    assert f"**{status}**" in editor.panel.status.content
    if status == "infeasible:required_feasible":
        assert "required_feasible[1] at (1.60, 1.60, 1.20): NOT feasible" in editor.panel.status.content


def test_a_broken_required_path_is_named_with_its_file_and_move_as_assess_names_it(tmp_path):
    from layout_opt.objective import assess
    from mss.evaluate import Evaluator

    (tmp_path / "paths").mkdir()
    (tmp_path / "paths" / "campaign.csv").write_text("x,y,z\n0,4,1.4\n1,4,1.4\n2,4,1.4\n")  # through the block at (1, 4)
    data = copy.deepcopy(SMALL_EXPERIMENT)
    data["constraints"]["required_paths"] = [{"file": "paths/campaign.csv", "point": "D"}]
    experiment, scene = load_experiment(write_experiment(tmp_path, data))
    editor = Editor(scene, experiment, port=0)
    try:
        assert editor.session.wait_idle().status.name == "ok"
        update = set_obstacle(editor, "block", x=1.0, y=4.0)
        journal = assess(update.scene, experiment, Evaluator())
        assert update.status.name == journal.status == "infeasible:required_path"
        assert update.status.detail == journal.detail and journal.detail.startswith("paths/campaign.csv: move ")
        assert f"**infeasible:required_path**: {journal.detail}" in editor.panel.status.content
    finally:
        editor.close()


def test_probe_names_the_cable_and_obstacle_or_the_tension_bound(editor):
    set_obstacle(editor, "block", x=3.0, y=2.5, yaw=0.0)
    scene = editor.session.scene
    blocked = np.array([3.0, 2.5, 1.0])  # inside the block
    editor.panel.probe.value = tuple(blocked)
    update = editor.session.wait_idle()
    result = check_points(scene, blocked[None])
    assert not update.probe.feasible and not result.feasible[0]
    assert update.probe.causes[0] == "cable p1 hits block"  # cable 0 is the lowest part inside a mesh
    assert "not feasible" in editor.panel.probe_text.content and "cable p1 hits block" in editor.panel.probe_text.content
    maps = update.maps
    low = maps.points[~maps.force_feasible & maps.collision_free & maps.kinematic_ok][0]  # only the tension fails
    editor.panel.probe.value = tuple(low)
    update = editor.session.wait_idle()
    result = check_points(scene, low[None])
    assert len(update.probe.causes) == 1
    cable = scene.mss.pulleys[int(result.tension.limiting_cable[0])].name
    assert any(f"cable {cable} would" in cause and f"{result.tension.margin[0]:.1f} N" in cause for cause in update.probe.causes)
    free = update.maps.points[update.maps.feasible][0]
    editor.panel.probe.value = tuple(free)
    update = editor.session.wait_idle()
    assert update.probe.feasible and update.probe.causes == ()
    assert "**feasible**" in editor.panel.probe_text.content


def test_a_click_puts_the_probe_at_its_height(editor):
    editor.panel.probe.value = (2.0, 2.0, 1.5)
    editor.session.wait_idle()

    class Click:
        ray_origin, ray_direction = (1.0, 1.0, 3.5), (0.5, 0.25, -1.0)

    editor._clicked(Click())
    update = editor.session.wait_idle()
    np.testing.assert_allclose(update.probe_point, (2.0, 1.5, 1.5))


def test_save_writes_a_new_scene_that_reloads_equal_and_guards_the_original(editor, tmp_path):
    set_obstacle(editor, "block", x=2.0, y=3.0, yaw=12.5)
    target = tmp_path / "elsewhere" / "edited.yaml"
    assert editor.save(target).startswith("not saved")  # no such folder
    target.parent.mkdir()
    assert editor.save(target) == f"saved to '{target}'"
    again = load_scene(target)
    assert again == editor.session.scene
    assert evaluate(again).volumes == editor.session.last.maps.volumes
    original = editor.original
    before = original.read_bytes()
    message = editor.save(original)
    assert "the original scene" in message and original.read_bytes() == before
    editor.panel.save_path.value = str(target)
    editor.panel.overwrite.value = True
    editor.panel.save_button.value = True  # a click: viser calls the button's callbacks
    assert editor.panel.save_message.content == f"saved to '{target}'"
    assert editor.panel.overwrite.value is False  # the confirmation is for one save only
    assert main(["evaluate", str(target), "--out", str(tmp_path / "out"), "--maps", "grid"]) == 0


def test_edit_opens_a_run_candidate_with_the_journals_volume_and_status(tmp_path):
    from layout_opt.commands import edit

    experiment = write_experiment(tmp_path, copy.deepcopy(MOVING_EXPERIMENT))
    run_dir = tmp_path / "run"
    assert main(["optimise", str(experiment), "--out", str(run_dir), "--no-record"]) == 0
    view = open_run(run_dir)
    chosen = next(c for c in view.candidates if c.status == "ok" and c.id > 0)
    args = type("Args", (), {"source": run_dir, "candidate": chosen.id, "experiment": None})
    scene, run_experiment, save_path = edit._open_candidate(args)
    assert save_path == tmp_path / f"run-candidate-{chosen.id}.yaml"
    editor = Editor(scene, run_experiment, port=0)
    try:
        update = editor.session.wait_idle()
        assert update.volumes == chosen.volumes
        statuses = {c.status for c in view.candidates[1:]}
        assert any(s.startswith("rejected:") for s in statuses) and "ok" in statuses
        for candidate in view.candidates[1:]:
            assert editor.session.status(view.layout(candidate)).name == candidate.status
    finally:
        editor.close()
    assert main(["edit", str(run_dir), "--candidate", "999"]) == 2


def test_edit_refuses_bad_input_in_one_line(tmp_path, capsys):
    scene = write_scene(tmp_path)
    assert main(["edit", str(tmp_path / "missing.yaml")]) == 2
    assert main(["edit", str(scene), "--candidate", "3"]) == 2
    other = copy.deepcopy(EXPERIMENT)
    other["search"] = {"obstacles": {"crate": {"x": [1.0, 2.0]}}}
    (tmp_path / "bad.yaml").write_text(yaml.safe_dump(other))
    assert main(["edit", str(scene), "--experiment", str(tmp_path / "bad.yaml")]) == 2
    errors = capsys.readouterr().err.strip().splitlines()
    assert len(errors) == 3 and all(line.startswith("mss-layout edit: error: ") for line in errors)
    assert "crate" in errors[2]


def test_the_command_serves_the_page_and_stops_on_ctrl_c(tmp_path):
    scene = write_scene(tmp_path)
    child = subprocess.Popen(
        [sys.executable, "-m", "layout_opt.cli", "edit", str(scene), "--port", "0"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        text=True, env=os.environ | {"PYTHONPATH": os.getcwd()}, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        url = None
        for line in child.stdout:
            match = re.search(r"serving test-lab at (http://\S+)", line)
            if match:
                url = match.group(1)
                break
        assert url is not None
        with urllib.request.urlopen(url, timeout=30) as response:
            assert response.status == 200 and b"<html" in response.read().lower()
        child.send_signal(signal.SIGINT)
        assert child.wait(timeout=30) == 0
        assert not list(tmp_path.glob("*-edited*.yaml"))  # nothing saved unasked
    finally:
        if child.poll() is None:
            child.kill()


@settings(max_examples=50, deadline=None)
@given(st.floats(-math.pi + 1e-6, math.pi - 1e-6))
def test_the_gizmo_turn_round_trips_yaw(yaw):
    assert quaternion_yaw(yaw_quaternion(yaw)) == pytest.approx(yaw, abs=1e-12)


def test_map_parts_by_label_hold_every_face_once():
    mesh = trimesh.creation.icosphere(subdivisions=2)
    labels = np.random.default_rng(0).integers(-1, 3, len(mesh.vertices))
    parts = split_by_label(mesh, labels)
    assert sorted(parts) == sorted(set(labels[mesh.faces[:, 0]]))
    triangles = np.concatenate([part.vertices[part.faces] for part in parts.values()])
    assert len(triangles) == len(mesh.faces)
    assert sorted(map(tuple, triangles.reshape(-1, 9))) == sorted(map(tuple, mesh.vertices[mesh.faces].reshape(-1, 9)))
    edges = box_edges((0, 0, 0), (1, 2, 3))
    assert sorted(np.linalg.norm(edges[:, 1] - edges[:, 0], axis=1).round(9)) == [1.0] * 4 + [2.0] * 4 + [3.0] * 4


def test_the_maps_drawn_are_the_stl_maps_coloured_as_the_recording(editor):
    from layout_opt.colours import obstacle_colour
    from mss.maps import map_mesh

    update = set_obstacle(editor, "block", x=2.0, y=2.0, yaw=0.0)
    maps = update.maps
    for name, mask in (("collision", ~maps.collision_free), ("force", ~maps.force_feasible)):
        nodes = editor.drawing.map_nodes[name]
        assert sum(len(node.faces) for node in nodes.values()) == len(map_mesh(maps.grid, mask).faces) > 0
    colours = set(editor.drawing.map_nodes["collision"])
    assert obstacle_colour(0) in colours and obstacle_colour(1) in colours  # the block's and the table's shadows


def test_a_gizmo_pose_moves_the_obstacle_by_its_floor_position_and_turn(editor):
    """As the page reports a drag: the gizmo's pose, read on viser's event loop."""
    import asyncio

    gizmo = editor.drawing.obstacle_gizmos["block"]
    gizmo.position, gizmo.wxyz = (2.6, 1.9, 0.0), yaw_quaternion(math.radians(75.0))
    asyncio.run(editor.drawing._obstacle_callback("block")(type("Event", (), {"target": gizmo})))
    update = editor.session.wait_idle()
    pose = update.scene.obstacle("block").pose
    assert pose.xyz == pytest.approx((2.6, 1.9, 0.0)) and pose.rpy[2] == pytest.approx(math.radians(75.0))
    assert editor.panel.obstacle_fields["block"]["yaw"].value == pytest.approx(75.0)
    assert update.maps.volumes == evaluate(update.scene).volumes
