"""The rerun recording, read back from the file: entities, the candidate timeline, the volumes."""

import copy
from collections import defaultdict

import numpy as np
import pytest
import trimesh
from rerun.chunk import RrdReader

from layout_opt.cli import main
from layout_opt.colours import obstacle_colour
from layout_opt.map_view import MapView
from layout_opt.run_dir import open_run
from layout_opt.recording import Recorder
from layout_opt.review_maps import display_map, display_mesh
from mss.evaluate import Evaluator, evaluate
from mss.scene import load_scene
from tests.layout_opt.conftest import MOVING_EXPERIMENT as EXPERIMENT
from tests.layout_opt.conftest import optimised_run, write_experiment



@pytest.fixture(scope="module", autouse=True)
def rerun_home(tmp_path_factory):
    """Keep rerun's config and analytics files out of the user's folders."""
    home = tmp_path_factory.mktemp("rerun-home")
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("XDG_CONFIG_HOME", str(home / "config"))
        patch.setenv("XDG_DATA_HOME", str(home / "data"))
        yield


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("recorded")
    return optimised_run(write_experiment(folder, copy.deepcopy(EXPERIMENT)), folder / "run")


def read(path) -> dict:
    """entity path -> list of (candidate or None if static, {component: value}) rows."""
    rows = defaultdict(list)
    for chunk in RrdReader(str(path)).stream().to_chunks():
        batch = chunk.to_record_batch()
        names = [n for n in batch.schema.names if ":" in n]
        times = batch.column("candidate").to_pylist() if "candidate" in batch.schema.names else [None] * batch.num_rows
        columns = {n: batch.column(n).to_pylist() for n in names}
        for row, time in enumerate(times):
            rows[chunk.entity_path].append((time, {n: columns[n][row] for n in names if columns[n][row] is not None}))
    return rows


def scalars(rows, entity) -> dict[int, float]:
    return {time: values["Scalars:scalars"][0] for time, values in rows[entity] if "Scalars:scalars" in values}


def test_recording_has_the_entities_and_the_candidate_timeline(run_dir):
    path = run_dir / "recording.rrd"
    rows = read(path)
    static = {
        "/lab", "/lab/workspace", "/lab/obstacles/block", "/lab/obstacles/table", "/lab/pulley_bounds/p1", "/legend",
    }
    per_candidate = {
        "/lab/pulleys", "/lab/cables", "/lab/platform", "/lab/maps/collision/block", "/lab/maps/collision/table",
        "/lab/maps/force", "/lab/feasible_points",
        "/lab/obstacles/block", "/volumes/feasible_m3", "/volumes/best_m3", "/parameters/block.x", "/parameters/p1.z", "/candidate",
    }
    assert static | per_candidate <= set(rows)
    for entity in static:
        assert any(time is None for time, _ in rows[entity]), entity
    for entity in per_candidate:
        assert any(time is not None for time, _ in rows[entity]), entity
    assert rows["/lab"][0][1]["ViewCoordinates:xyz"] is not None
    assert "/lab/obstacles/table" not in {e for e, r in rows.items() if any(t is not None for t, _ in r)}, "a fixed obstacle is static"
    reader = RrdReader(str(path))
    assert reader.blueprints(), "the default blueprint is in the file"
    chunks = list(reader.stream().to_chunks())
    assert any("candidate" in chunk.timeline_names for chunk in chunks)
    assert not any("log_time" in chunk.timeline_names for chunk in chunks)


def test_logged_volumes_equal_the_journal(run_dir):
    rows = read(run_dir / "recording.rrd")
    candidates = open_run(run_dir).candidates
    logged = scalars(rows, "/volumes/feasible_m3")
    evaluated = [c for c in candidates if c.evaluated and "feasible_m3" in c.volumes]
    rejected = [c for c in candidates if c.status.startswith("rejected:")]
    assert len(evaluated) == 7 and rejected, "the test run should have both kinds"
    for c in evaluated:
        assert logged[c.id] == c.volumes["feasible_m3"]
        assert scalars(rows, "/volumes/force_infeasible_m3")[c.id] == c.volumes["force_infeasible_m3"]
    assert set(logged) == {c.id for c in evaluated}
    texts = {time: values["TextDocument:text"][0] for time, values in rows["/candidate"]}
    assert set(texts) == {c.id for c in candidates} | {len(candidates)}  # and the best shown again at the end
    parameters = scalars(rows, "/parameters/block.x")
    for c in rejected:
        assert c.status in texts[c.id] and parameters[c.id] == c.values[0]
        assert all(time != c.id for entity in ("/lab/cables", "/lab/pulleys", "/lab/maps/collision/block") for time, _ in rows[entity])
    best, running = scalars(rows, "/volumes/best_m3"), None
    for c in candidates:
        if c.status == "ok":
            running = max(running or 0.0, c.volumes["feasible_m3"])
        assert best.get(c.id) == running


def latest_at(rows, entity, time):
    """The viewer's value of `entity` at `time`: its latest entry at or before it (None: none, or cleared)."""
    earlier = [(t, v) for t, v in rows[entity] if t is not None and t <= time]
    if not earlier:
        return None
    values = max(earlier, key=lambda entry: entry[0])[1]
    return None if "Clear:is_recursive" in values else values


def test_every_evaluated_candidate_shows_its_own_maps(run_dir):
    """At each evaluated candidate the viewer shows that candidate's collision map (per obstacle,
    in the obstacle's colour) and force map (coloured by cause), as drawn from its evaluation."""
    rows = read(run_dir / "recording.rrd")
    view = open_run(run_dir)
    evaluator = Evaluator()
    for candidate in [c for c in view.candidates if c.evaluated]:
        maps = MapView.of(evaluator.evaluate(view.space.layout(candidate.values, baseline=candidate.id == 0)))
        for index, (obstacle, mask) in enumerate(maps.failing_by_obstacle("collision").items()):
            shown, expected = latest_at(rows, f"/lab/maps/collision/{obstacle}", candidate.id), display_map(maps.grid, mask)
            if not len(expected.faces):
                assert shown is None, (candidate.id, obstacle)
                continue
            np.testing.assert_allclose(shown["Mesh3D:vertex_positions"], expected.vertices, atol=1e-5)
            assert shown["Mesh3D:triangle_indices"] == expected.faces.tolist()
            assert shown["Mesh3D:albedo_factor"][0] >> 8 == int.from_bytes(bytes(obstacle_colour(index)), "big")
        shown, expected = latest_at(rows, "/lab/maps/force", candidate.id), display_map(maps.grid, maps.failing("force"))
        np.testing.assert_allclose(shown["Mesh3D:vertex_positions"], expected.vertices, atol=1e-5)
        assert len(shown["Mesh3D:vertex_colors"]) == len(expected.vertices)
    # the pulley p1 moves, so the force map changes with (almost) every candidate
    assert len([t for t, _ in rows["/lab/maps/force"] if t is not None]) >= 2


def test_no_record_writes_no_recording(tmp_path):
    experiment = write_experiment(tmp_path, {**copy.deepcopy(EXPERIMENT), "optimiser": {"method": "cmaes", "budget": 2, "seed": 0, "workers": 1}})
    assert main(["optimise", str(experiment), "--out", str(tmp_path / "run"), "--no-record"]) == 0
    assert not (tmp_path / "run" / "recording.rrd").exists()
    assert not any(p.name.endswith(".partial") or ".partial-" in p.name for p in (tmp_path / "run").iterdir())


def test_evaluate_records_one_scene_as_candidate_zero(tmp_path, scene_file):
    rrd = tmp_path / "review" / "scene.rrd"
    assert main(["evaluate", str(scene_file), "--out", str(tmp_path / "out"), "--rrd", str(rrd), "--maps", "grid"]) == 0
    rows = read(rrd)
    assert scalars(rows, "/volumes/feasible_m3") == {0: evaluate(load_scene(scene_file)).volumes["feasible"]}
    assert {"/lab/maps/collision/block", "/lab/maps/collision/table", "/lab/maps/force", "/lab/feasible_points", "/candidate"} <= set(rows)
    assert main(["evaluate", str(scene_file), "--out", str(tmp_path / "out"), "--rrd", str(tmp_path)]) == 2


def test_display_mesh_decimates_large_meshes_only():
    sphere = trimesh.creation.icosphere(subdivisions=5)
    assert display_mesh(sphere, max_faces=len(sphere.faces)) is sphere
    small = display_mesh(sphere, max_faces=2000)
    assert 0 < len(small.faces) <= 2000
    np.testing.assert_allclose(np.linalg.norm(small.vertices, axis=1), 1.0, atol=0.05)


def test_a_killed_recorders_partial_file_is_removed(tmp_path, scene_file):
    dead = tmp_path / ".scene.rrd.partial-999999999"
    dead.write_bytes(b"half a recording")
    foreign = tmp_path / ".scene.rrd.partial-notes"
    foreign.write_text("not ours")
    with Recorder(tmp_path / "scene.rrd", load_scene(scene_file)):
        pass
    assert not dead.exists() and foreign.exists() and (tmp_path / "scene.rrd").is_file()


def blueprint_stores(path) -> list[dict]:
    """Per blueprint in the file (the reader lists them in no set order): entity path -> {component: value}."""
    reader = RrdReader(str(path))
    stores = []
    for store in reader.blueprints():
        found = {}
        for chunk in reader.stream(store=store).to_chunks():
            batch = chunk.to_record_batch()
            found[chunk.entity_path] = {n: batch.column(n).to_pylist()[-1] for n in batch.schema.names if ":" in n}
        stores.append(found)
    return stores


def test_it_opens_on_the_best_with_a_best_marker_and_the_force_map_hidden(run_dir):
    rows = read(run_dir / "recording.rrd")
    candidates = open_run(run_dir).candidates
    best = best_of([c for c in candidates if c.status == "ok"])
    end = len(candidates)  # the viewer opens at the end of the timeline: the best is shown there
    texts = {time: values["TextDocument:text"][0] for time, values in rows["/candidate"]}
    assert texts[end].startswith("# The run's best") and f"## Candidate {best.id} " in texts[end]
    at_end = [v for t, v in rows["/lab/obstacles/block"] if t == end][0]
    at_best = [v for t, v in rows["/lab/obstacles/block"] if t == best.id][0]
    assert at_end["Transform3D:translation"] == at_best["Transform3D:translation"]
    assert max(t for t, _ in rows["/lab/pulleys"]) == end
    assert not any(t == end for t, _ in rows["/volumes/feasible_m3"])  # no scalar: plots stay per candidate
    # the best marker: logged where the best so far changes, naming it
    marks = {t: v["TextDocument:text"][0] for t, v in rows["/best"]}
    running, changes = None, {}
    for c in candidates:
        if c.status == "ok" and (running is None or c.volumes["feasible_m3"] > running):
            running, changes[c.id] = c.volumes["feasible_m3"], f"candidate {c.id}"
    assert set(marks) == set(changes) and all(changes[t] in marks[t] for t in marks)
    assert f"candidate {best.id}" in marks[max(marks)]
    stores = blueprint_stores(run_dir / "recording.rrd")
    titles = [[v["ViewBlueprint:display_name"][0] for v in store.values() if "ViewBlueprint:display_name" in v] for store in stores]
    final = [store for store, names in zip(stores, titles) if any(f"opens on the best, candidate {best.id}" in n for n in names)]
    assert len(stores) == 2 and len(final) == 1  # the blueprint at the start, and the one sent at the end
    assert final[0]["/time_panel"]["TimePanelBlueprint:timeline"] == ["candidate"]
    for store in stores:
        hidden = {e for e, v in store.items() if v.get("EntityBehavior:visible") == [False]}
        assert len(hidden) == 1 and "/overrides/lab/maps/force/" in hidden.pop()


def best_of(ok):
    return max(ok, key=lambda c: (c.volumes["feasible_m3"], -c.id))
