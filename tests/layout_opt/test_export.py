"""The export bundle: the scene reproduces the journal, closed maps, moves in words, clean replacement,
bad RUN_DIR and candidate ids refused before anything is written."""

import copy
import json
import math
import os
import signal
import subprocess
import sys
import time

import pytest
import trimesh

from layout_opt.cli import main
from layout_opt.export import MANIFEST
from layout_opt.report import obstacle_change, pulley_change
from layout_opt.run_dir import open_run
from mss.evaluate import evaluate
from mss.scene import Pose, load_scene
from tests.layout_opt.conftest import MOVING_EXPERIMENT as EXPERIMENT
from tests.layout_opt.conftest import optimised_run, write_experiment

STEMS = ("collision_map", "force_map", "infeasible_map")


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("exported")
    return optimised_run(write_experiment(folder, copy.deepcopy(EXPERIMENT)), folder / "run", "--no-record")


@pytest.fixture(scope="module")
def candidates(run_dir):
    return open_run(run_dir).candidates


@pytest.fixture(scope="module")
def bundle(run_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("bundles") / "best"
    assert main(["export", str(run_dir), "--out", str(out)]) == 0
    return out


def best_of(candidates):
    ok = [c for c in candidates if c.status == "ok"]
    return max(ok, key=lambda c: (c.volumes["feasible_m3"], -c.id))


def test_bundle_holds_every_file(bundle):
    names = {p.relative_to(bundle).as_posix() for p in bundle.rglob("*") if p.is_file()}
    expected = {"scene.yaml", "mss.urdf", "lab.urdf", "lab.scene", "floorplan.png", "report.md", "summary.json", MANIFEST, "meshes/block.stl"}
    expected |= {f"{stem}{suffix}.stl" for stem in STEMS for suffix in ("", "_E")}
    assert names == expected
    assert "meshes/block.stl" in (bundle / "scene.yaml").read_text()
    assert (bundle / "floorplan.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert '<robot name="mss_test-lab">' in (bundle / "mss.urdf").read_text()


def test_bundle_maps_are_safe_and_say_so(bundle):
    summary = json.loads((bundle / "summary.json").read_text())
    safe = summary["safe_maps"]
    assert set(safe["volume_m3"]) == {"collision_infeasible", "force_infeasible", "infeasible"}
    report = (bundle / "report.md").read_text()
    assert "**conservative**" in report and "lab frame B" in report and "coupling point E" in report
    assert f"{safe['over_reach_m']['force_infeasible']:.4f} m (force)" in report
    for stem in STEMS:
        header = (bundle / f"{stem}_E.stl").read_bytes()[:80].decode("ascii")
        assert header.startswith("mss-layout safe map: every non-feasible E inside; over-reach <= ") and "frame B" in header
        assert trimesh.load_mesh(bundle / f"{stem}.stl").is_watertight


def test_exported_scene_reproduces_the_journal_exactly(bundle, candidates):
    best = best_of(candidates)
    maps = evaluate(load_scene(bundle / "scene.yaml"))
    assert maps.volumes["feasible"] == best.volumes["feasible_m3"]
    assert maps.volumes["collision_infeasible"] == best.volumes["collision_infeasible_m3"]
    assert maps.volumes["force_infeasible"] == best.volumes["force_infeasible_m3"]
    summary = json.loads((bundle / "summary.json").read_text())
    assert summary["volume_m3"]["feasible"] == best.volumes["feasible_m3"] and summary["run"]["candidate"] == best.id
    p1 = load_scene(bundle / "scene.yaml").mss.pulley_positions[0]
    assert p1[2] == best.values[3]
    assert "gives exactly the volumes" in (bundle / "report.md").read_text()


def test_stl_maps_are_closed_with_positive_volume(bundle):
    for stem in STEMS:
        d = trimesh.load(bundle / f"{stem}.stl")
        e = trimesh.load(bundle / f"{stem}_E.stl")
        assert d.is_watertight and d.volume > 0, stem
        assert e.is_watertight and math.isclose(e.volume, d.volume, rel_tol=1e-6)
        assert math.isclose(d.bounds[0][2] - e.bounds[0][2], 0.35, abs_tol=1e-6)


def test_report_names_the_moves_in_words(run_dir, candidates, tmp_path):
    chosen = next(c for c in candidates if c.status == "ok" and c.id > 0)
    out = tmp_path / "bundle"
    assert main(["export", str(run_dir), "--candidate", str(chosen.id), "--out", str(out), "--maps", "grid"]) == 0
    report = (out / "report.md").read_text()
    dx, dy = chosen.values[0] - 3.0, chosen.values[1] - 2.5
    assert f"move block {abs(dx):.2f} m in {'+' if dx > 0 else '-'}x and {abs(dy):.2f} m in {'+' if dy > 0 else '-'}y, turn it " in report
    dz = chosen.values[3] - 3.5
    assert f"move pulley p1 {abs(dz):.2f} m {'up' if dz > 0 else 'down'}" in report
    assert "| feasible |" in report and "m^3" in report and "%" in report


def test_change_words():
    before = Pose(xyz=(3.0, 2.5, 0.0))
    after = Pose(xyz=(4.2, 2.1, 0.0), rpy=(0.0, 0.0, math.radians(30)))
    assert obstacle_change("mockup_satellite", before, after) == (
        "move mockup_satellite 1.20 m in +x and 0.40 m in -y, turn it 30 degrees counter-clockwise (seen from above)"
    )
    assert obstacle_change("table", Pose(rpy=(0, 0, 3.0)), Pose(rpy=(0, 0, -3.0))) == (
        "turn table 16.2 degrees counter-clockwise (seen from above)"
    )
    assert obstacle_change("table", before, before) is None
    assert pulley_change("p1", (-0.5, -0.5, 3.5), (-0.7, -0.5, 3.6)) == "move pulley p1 0.20 m in -x and 0.10 m up"
    assert pulley_change("p1", (0, 0, 3.5), (0, 0, 3.5)) is None


def test_second_export_replaces_the_bundle_cleanly(run_dir, candidates, tmp_path):
    out = tmp_path / "bundle"
    assert main(["export", str(run_dir), "--out", str(out), "--maps", "grid"]) == 0
    first = {p.name: p.read_bytes() for p in out.iterdir() if p.suffix in (".yaml", ".md", ".json", ".stl")}
    manifest = json.loads((out / MANIFEST).read_text())
    manifest["files"].append("meshes/old_fixture.stl")  # as if an earlier export had used another mesh
    (out / MANIFEST).write_text(json.dumps(manifest))
    (out / "meshes" / "old_fixture.stl").write_bytes(b"stale")
    (out / "notes.txt").write_text("the lab team's own notes")
    other = next(c for c in candidates if c.status == "ok" and c.id != best_of(candidates).id)
    assert main(["export", str(run_dir), "--candidate", str(other.id), "--out", str(out), "--maps", "grid"]) == 0
    assert not (out / "meshes" / "old_fixture.stl").exists()
    assert (out / "notes.txt").read_text() == "the lab team's own notes"
    assert not [p for p in out.rglob("*") if ".tmp" in p.name]
    assert json.loads((out / "summary.json").read_text())["run"]["candidate"] == other.id
    assert main(["export", str(run_dir), "--out", str(out), "--maps", "grid"]) == 0
    again = {p.name: p.read_bytes() for p in out.iterdir() if p.suffix in (".yaml", ".md", ".json", ".stl")}
    assert again == first


def test_an_export_killed_mid_build_leaves_a_partial_folder_that_the_next_export_removes(run_dir, tmp_path):
    out = tmp_path / "bundle"
    command = [sys.executable, "-m", "layout_opt.cli", "export", str(run_dir), "--out", str(out), "--maps", "grid"]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=os.environ | {"PYTHONPATH": os.getcwd()})
    partial = tmp_path / f".bundle.partial-{process.pid}"
    while process.poll() is None and not partial.is_dir():
        time.sleep(0.005)
    process.send_signal(signal.SIGKILL)
    assert process.wait(timeout=60) == -signal.SIGKILL, "the export finished before it was killed"
    assert partial.is_dir() and not out.exists()
    assert main(["export", str(run_dir), "--out", str(out), "--maps", "grid"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bundle"]
    assert (out / MANIFEST).is_file()


@pytest.mark.parametrize("setup, expected", [
    ("missing", "is not a folder"),
    ("empty", "not a run folder"),
    ("bad-run-json", "corrupted"),
    ("bad-study", "not a readable run journal"),
])
def test_bad_run_dir_is_refused_before_writing(tmp_path, run_dir, capsys, setup, expected):
    bad = tmp_path / "bad"
    if setup != "missing":
        bad.mkdir()
    if setup in ("bad-run-json", "bad-study"):
        (bad / "study.db").write_bytes((run_dir / "study.db").read_bytes() if setup == "bad-run-json" else b"not a database")
        (bad / "run.json").write_text("{not json" if setup == "bad-run-json" else (run_dir / "run.json").read_text())
    out = tmp_path / "out"
    assert main(["export", str(bad), "--out", str(out)]) == 2
    message = capsys.readouterr().err
    assert expected in message and len(message.strip().splitlines()) == 1
    assert not out.exists()


@pytest.mark.parametrize("which, expected", [("999", "no such candidate"), ("rejected", "rejected before evaluation"), ("-1", "no such candidate")])
def test_bad_candidate_is_refused_before_writing(tmp_path, run_dir, candidates, capsys, which, expected):
    if which == "rejected":
        which = str(next(c.id for c in candidates if c.status.startswith("rejected:")))
    out = tmp_path / "out"
    assert main(["export", str(run_dir), "--candidate", which, "--out", str(out)]) == 2
    message = capsys.readouterr().err
    assert expected in message and len(message.strip().splitlines()) == 1
    assert not out.exists()


def test_foreign_out_folder_is_refused(tmp_path, run_dir, capsys):
    out = tmp_path / "project"
    out.mkdir()
    (out / "scene.yaml").write_text("name: my own scene\n")
    assert main(["export", str(run_dir), "--out", str(out)]) == 2
    assert "holds no export bundle" in capsys.readouterr().err
    assert (out / "scene.yaml").read_text() == "name: my own scene\n"


def test_bundle_lab_files_hold_the_layout_and_its_maps(bundle):
    import numpy as np
    import yourdfpy

    from mss.lab_files import read_planning_scene

    scene = load_scene(bundle / "scene.yaml")
    maps = [stem + suffix for stem in STEMS for suffix in ("", "_E") if len(trimesh.load(bundle / f"{stem}{suffix}.stl").faces)]
    robot = yourdfpy.URDF.load(str(bundle / "lab.urdf"), build_collision_scene_graph=True, load_collision_meshes=True)
    _, objects = read_planning_scene((bundle / "lab.scene").read_text())
    assert list(objects) == [o.name for o in scene.obstacles] + maps and len(maps) >= 4
    for obstacle in scene.obstacles:
        np.testing.assert_allclose(robot.get_transform(obstacle.name, "world"), obstacle.transform, atol=1e-12)
        np.testing.assert_allclose(objects[obstacle.name].pose, obstacle.transform, atol=1e-12)
    assert len(robot.collision_scene.geometry) == len(scene.obstacles) + len(maps)  # every mesh file found


def test_export_json_names_the_bundle(run_dir, candidates, tmp_path, capsys):
    out = tmp_path / "bundle"
    assert main(["export", str(run_dir), "--out", str(out), "--json", "--maps", "grid"]) == 0
    result = json.loads(capsys.readouterr().out)
    best = best_of(candidates)
    assert (result["command"], result["exit_status"], result["candidate"]) == ("export", 0, best.id)
    assert result["volume_m3"]["after"]["feasible"] == best.volumes["feasible_m3"]
    assert sorted(result["files"]) == sorted(json.loads((out / MANIFEST).read_text())["files"])


def test_a_best_on_a_search_bound_is_flagged_and_the_report_has_relative_paths_only(tmp_path, capsys):
    """An exhaustive 2 x 2 grid puts every candidate on its bounds."""
    data = {**copy.deepcopy(EXPERIMENT), "optimiser": {"method": "exhaustive", "budget": 5, "seed": 0, "workers": 1}}
    data["search"] = {"obstacles": {"block": {"x": [1.5, 4.5], "y": [1.5, 3.5]}}}
    experiment = write_experiment(tmp_path / "lab", data)
    run_dir, out = tmp_path / "runs" / "grid", tmp_path / "bundles" / "grid"
    assert main(["optimise", str(experiment), "--out", str(run_dir), "--no-record"]) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last.startswith("best: candidate") and last.count("; warning: block.") == 2 and "search bound" in last
    assert main(["export", str(run_dir), "--out", str(out)]) == 0
    report = (out / "report.md").read_text()
    assert report.count("**Warning**: block.") == 2 and "widen that bound in the experiment" in report
    assert str(tmp_path) not in report and "Run folder `../../runs/grid`" in report
    assert "experiment `../../lab/experiment.yaml`" in report
    summary = json.loads((out / "summary.json").read_text())
    best = open_run(run_dir).candidates[summary["run"]["candidate"]]
    baseline = evaluate(load_scene(tmp_path / "lab" / "scene.yaml")).volumes
    assert summary["baseline_volume_m3"] == baseline and summary["volume_m3"]["feasible"] == best.volumes["feasible_m3"]
    (move,) = summary["moves"]
    assert move["obstacle"] == "block" and move["to"]["xyz"][:2] == best.values and move["from"]["xyz"] == [3.0, 2.5, 0.0]
    assert move["words"] in report and len(summary["near_bounds"]) == 2
