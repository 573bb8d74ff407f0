"""A run is what it claims to be (issue 18): a resume runs on with the stored settings and the
same geometry, a RUN_DIR is used by one process at a time, and a journal that is not the run's
is refused. Every refusal: one line, exit 2, the run folder byte-for-byte as before."""

import copy
import json
import shutil
import sqlite3

import optuna
import pytest
import trimesh

from layout_opt.cli import main
from layout_opt.journal import STUDY_NAME, Candidate, Journal, read_only_url
from layout_opt.run_dir import _lock, journal_url
from tests.helpers import folder_digest
from tests.layout_opt.conftest import SMALL_EXPERIMENT, write_experiment


def _optimise(experiment, run_dir, *extra):
    return main(["optimise", str(experiment), "--out", str(run_dir), "--no-record", *map(str, extra)])


def _evaluated(run_dir) -> int:
    with sqlite3.connect(run_dir / "study.db") as db:
        return db.execute("SELECT count(*) FROM trial_user_attributes WHERE key = 'status' AND value_json != '\"rejected:floor\"'").fetchone()[0]


def _refused(capsys, expected, folder, *argv):
    before = folder_digest(folder)
    code = _optimise(*argv)
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err, err
    for part in expected:
        assert part in err, err
    assert folder_digest(folder) == before
    return err


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    """A finished run of budget 3 (the file says 12): its experiment and RUN_DIR, made once."""
    folder = tmp_path_factory.mktemp("finished")
    experiment = write_experiment(folder)
    assert _optimise(experiment, folder / "run", "--budget", 3) == 0
    return experiment, folder / "run"


@pytest.fixture
def short_run(finished_run, tmp_path):
    """A copy of the finished run's RUN_DIR for one test (its experiment is shared: do not edit it)."""
    experiment, run_dir = finished_run
    shutil.copytree(run_dir, tmp_path / "run")
    return experiment, tmp_path / "run"


def test_a_resume_keeps_the_stored_settings_and_a_larger_budget_extends_it(short_run, capsys):
    experiment, run_dir = short_run
    info = (run_dir / "run.json").read_bytes()
    assert _optimise(experiment, run_dir, "--resume") == 0
    assert "not the file's (budget 12)" in capsys.readouterr().out
    assert _evaluated(run_dir) == 3 and (run_dir / "run.json").read_bytes() == info
    _refused(capsys, ("--budget 2: the run in", "was made with budget 3 (run.json)", "a larger --budget extends it"), run_dir,
             experiment, run_dir, "--resume", "--budget", 2)
    _refused(capsys, ("--workers 2:", "was made with workers 1"), run_dir, experiment, run_dir, "--resume", "--workers", 2)
    _refused(capsys, ("--method exhaustive:", "was made with method cmaes"), run_dir, experiment, run_dir, "--resume", "--method", "exhaustive")
    assert _optimise(experiment, run_dir, "--resume", "--budget", 5) == 0
    assert "budget 3 -> 5" in capsys.readouterr().out
    assert _evaluated(run_dir) == 5
    assert json.loads((run_dir / "run.json").read_text())["settings"]["budget"] == 5


def test_a_changed_mesh_is_refused_on_resume_and_on_export(tmp_path, capsys):
    experiment, run_dir = write_experiment(tmp_path), tmp_path / "run"
    assert _optimise(experiment, run_dir, "--budget", 2) == 0
    trimesh.creation.box(extents=[1.0, 0.8, 1.7]).apply_translation([0, 0, 0.85]).export(tmp_path / "meshes" / "block.stl")
    _refused(capsys, ("belongs to another run", "the mesh file of block (its contents)"), tmp_path, experiment, run_dir, "--resume")
    before = folder_digest(tmp_path)
    assert main(["export", str(run_dir), "--out", str(tmp_path / "bundle")]) == 2
    assert "the mesh file of block (its contents)" in capsys.readouterr().err
    assert folder_digest(tmp_path) == before


def test_a_run_dir_in_use_by_a_live_process_is_refused(short_run, capsys):
    experiment, run_dir = short_run
    holder = _lock(run_dir)  # as a running optimise holds it (another open file: flock conflicts)
    try:
        _refused(capsys, ("is in use by mss-layout process", "wait until it ends"), run_dir, experiment, run_dir, "--resume")
    finally:
        holder.close()
    fresh = run_dir.parent / "fresh"
    fresh.mkdir()
    holder = _lock(fresh)
    try:
        _refused(capsys, ("is in use by",), fresh, experiment, fresh)
    finally:
        holder.close()


def test_a_foreign_sqlite_file_named_study_db_is_refused_and_left_alone(tmp_path, capsys):
    experiment = write_experiment(tmp_path)
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    with sqlite3.connect(run_dir / "study.db") as db:
        db.execute("CREATE TABLE accounts (id INTEGER, owner TEXT)")
    _refused(capsys, ("study.db: a database of another program (tables: accounts)",), run_dir, experiment, run_dir, "--resume")


@pytest.mark.parametrize("damage", ["emptied", "deleted"])
def test_a_lost_journal_is_refused_not_silently_restarted(short_run, capsys, damage):
    experiment, run_dir = short_run
    journal = run_dir / "study.db"
    journal.write_bytes(b"") if damage == "emptied" else journal.unlink()
    state = "is empty (0 bytes)" if damage == "emptied" else "is missing"
    _refused(capsys, (f"the run's journal {state}", "cannot be resumed"), run_dir, experiment, run_dir, "--resume")


@pytest.mark.parametrize("change", ["required_point_in_the_block", "region_outside_the_workspace"])
def test_a_baseline_without_volume_ends_the_run_cleanly(tmp_path, capsys, change):
    data = copy.deepcopy(SMALL_EXPERIMENT)
    if change == "required_point_in_the_block":
        data["constraints"]["required_feasible"] = [[3.0, 2.5, 1.0]]
    else:
        data["objective"] = {"region": {"min": [10.0, 10.0, 10.0], "max": [11.0, 11.0, 11.0]}}
    run_dir = tmp_path / "run"
    assert _optimise(write_experiment(tmp_path, data), run_dir, "--budget", 3) == 0
    out = capsys.readouterr().out
    assert "best: candidate" in out and "Traceback" not in out
    summary = json.loads((run_dir / "best" / "summary.json").read_text())
    assert summary["improvement_ratio"] is None
    assert ("infeasible:required_feasible, so it has no volume" in out) == (change == "required_point_in_the_block")


def test_export_reads_the_journal_read_only(short_run, tmp_path, capsys):
    experiment, run_dir = short_run
    before = folder_digest(run_dir)
    assert main(["export", str(run_dir), "--out", str(tmp_path / "bundle"), "--maps", "grid"]) == 0, capsys.readouterr().err
    assert folder_digest(run_dir) == before
    url = read_only_url(journal_url(run_dir))
    meta = optuna.load_study(study_name=STUDY_NAME, storage=url).user_attrs["meta"]
    journal = Journal(url, meta, read_only=True)  # what export opens: it cannot write, so a read-only RUN_DIR works
    with pytest.raises(Exception) as caught:
        journal.propose([Candidate(len(journal.candidates()), 9, [3.0, 2.5])])
    assert "readonly" in str(caught.value.__cause__ or caught.value)


def test_a_dead_drivers_claims_from_another_host_cost_no_wait(short_run, capsys, monkeypatch):
    experiment, run_dir = short_run
    with sqlite3.connect(run_dir / "study.db") as db:  # as left by a driver killed on another machine
        db.execute("CREATE TABLE IF NOT EXISTS mss_layout_claims (study VARCHAR(256), item VARCHAR(64), owner VARCHAR(256) NOT NULL, "
                   "beat FLOAT NOT NULL, PRIMARY KEY (study, item))")  # the sole driver of RUN_DIR/study.db takes no claims
        for item in ("generation:2", "generation:3", "candidate:3", "candidate:4"):
            db.execute("INSERT OR REPLACE INTO mss_layout_claims VALUES ('mss-layout', ?, 'elsewhere:4242:deadbeef', 1e12)", (item,))
    import layout_opt.run

    def no_waiting(seconds):
        raise AssertionError("the resume waited for another driver's claim")

    monkeypatch.setattr(layout_opt.run.time, "sleep", no_waiting)
    assert _optimise(experiment, run_dir, "--resume", "--budget", 5) == 0, capsys.readouterr().err
    assert _evaluated(run_dir) == 5


def test_a_damaged_journal_page_is_refused_in_one_line(short_run, tmp_path, capsys):
    experiment, run_dir = short_run
    journal = run_dir / "study.db"
    data = bytearray(journal.read_bytes())
    data[2 * 4096: 2 * 4096 + 200] = bytes(range(200))  # a page of the schema, not the header
    journal.write_bytes(bytes(data))
    _refused(capsys, ("study.db", "journal"), run_dir, experiment, run_dir, "--resume")
    before = folder_digest(tmp_path)
    assert main(["export", str(run_dir), "--out", str(tmp_path / "bundle")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and "study.db" in err
    assert folder_digest(tmp_path) == before


def test_a_failing_export_leaves_the_previous_bundle_whole(short_run, tmp_path, capsys, monkeypatch):
    experiment, run_dir = short_run
    bundle = tmp_path / "bundle"
    assert main(["export", str(run_dir), "--out", str(bundle), "--candidate", "0", "--maps", "grid"]) == 0
    (tmp_path / "file").write_text("x")
    capsys.readouterr()
    import layout_opt.export

    def full(*args, **kwargs):
        raise OSError(28, "No space left on device", "floorplan.png")

    monkeypatch.setattr(layout_opt.export, "floorplan_png", full)
    for out in (bundle, tmp_path / "new" / "bundle", tmp_path / "file" / "bundle"):
        before = folder_digest(tmp_path)
        assert main(["export", str(run_dir), "--out", str(out), "--maps", "grid"]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "Traceback" not in err and ("No space left" in err or "cannot be made under it" in err), err
        assert folder_digest(tmp_path) == before


def test_refine_on_a_search_that_moves_obstacles_says_they_stay(tmp_path, capsys):
    data = copy.deepcopy(SMALL_EXPERIMENT)
    data["search"]["pulleys"] = {"p1": {"z": [3.3, 3.7]}}
    assert _optimise(write_experiment(tmp_path, data), tmp_path / "run", "--method", "refine", "--budget", 1) == 0
    assert "warning: --method refine moves pulleys only: block.x, block.y stay as the scene has them" in capsys.readouterr().err

