"""Values at their extremes, as an adversarial user types them (issue 18): every one refused in one
line in the file's words (no pydantic wording) saying what to do, exit 2, nothing written.

Each refusal comes before any evaluation, so the table is cheap; the catalogue of other bad inputs
is in tests/test_bad_inputs.py.
"""

import json
import shutil
import sqlite3
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from layout_opt.cli import main
from tests.helpers import edited, folder_digest, scene_dict, write_scene
from tests.layout_opt.conftest import SMALL_EXPERIMENT, write_experiment
from tests.layout_opt.test_interrupts import ENV
from tests.test_bad_inputs import _refused

PYDANTIC_WORDS = ("Input should", "constrained-float", "lax-or-strict", "<class", "instance of", "after validation")


@pytest.mark.parametrize("keys, value, expected", [
    (("mss", "cable_diameter"), True, "mss.cable_diameter: true is not a number (write a number"),
    (("mss", "cable_diameter"), None, "mss.cable_diameter: an empty value is not a number"),
    (("mss", "cable_diameter"), -1.0, "mss.cable_diameter: -1.0 is out of range (give a value above 0"),
    (("mss", "platform_diameter"), float("nan"), "mss.platform_diameter: nan is not a finite number (give a finite number"),
    (("mss", "suspension_force"), float("inf"), "mss.suspension_force: inf is not a finite number"),
    (("mss", "suspension_force"), [400.0, 500.0, 600.0], "mss.suspension_force: has 3 item(s) (give at most 2)"),
    (("mss", "coupling_offset"), 1e300, "mss.coupling_offset: 1e+300 m is larger than the workspace (7.84 m across)"),  # numpy overflowed
    (("mss", "pulleys", 0, "position", 2), 1e300, "mss.pulleys[0] (p1).position: 1e+300 m is beyond any lab"),
    (("mss", "pulleys"), "three", "mss.pulleys: three is not a list"),
    (("workspace", "max", 2), 1e300, "workspace.max: 1e+300 m is beyond any lab"),  # was a ZeroDivisionError
    (("workspace", "spacing"), [1e-6, 1e-6, 1e-6], "workspace.spacing: the grid has 6.88e+19 points"),  # was a numpy ValueError
    (("obstacles", 1, "box", 1), 1e300, "obstacles[1] (table).box: 1e+300 m is beyond any lab"),
    (("obstacles", 0, "pose", "xyz", 0), -1e300, "obstacles[0] (block).pose.xyz: -1e+300 m is beyond any lab"),
    (("obstacles", 1, "pose", "xyz"), [1.0, 2.0], "obstacles[1] (table).pose.xyz: has 2 value(s), needs 3 (give 3 values"),
    (("obstacles", 0, "mesh"), 5, "obstacles[0] (block).mesh: 5 is not a file path"),
    (("obstacles", 1, "pose"), "here", "obstacles[1] (table).pose: here is not a mapping of keys (write it as key: value with keys xyz, rpy)"),
    (("obstacles",), {"block": 1}, "obstacles: a mapping is not a list"),
    (("name",), [1], "name: a list is not text"),
])
def test_a_bad_scene_value_is_refused_in_the_files_words(tmp_path, capsys, keys, value, expected):
    scene = write_scene(tmp_path, edited(scene_dict(), keys, value))
    err = _refused(["evaluate", scene, "--out", tmp_path / "out"], capsys, expected, tmp_path, out=tmp_path / "out")
    assert not any(word in err for word in PYDANTIC_WORDS), err


@pytest.mark.parametrize("keys, value, expected", [
    (("optimiser", "budget"), 2.5, "optimiser.budget: 2.5 is not a whole number"),
    (("optimiser", "method"), "cma", "optimiser.method: 'cma' is not one of the choices (did you mean 'cmaes'?"),
    (("constraints", "required_paths"), [{"file": "path.csv", "point": "X"}], "constraints.required_paths[0].point: 'X' is not one of the choices (use one of: D, E)"),
    (("search", "obstacles", "block", "x"), [-1e300, 1e300], "search.obstacles.block.x: [-1e+300, 1e+300] is beyond any lab"),
    (("search", "obstacles", "block", "x"), [1.0, 2.0, 3.0], "search.obstacles.block.x: has 3 item(s)"),
    (("constraints", "clearance"), 1e9, "constraints.clearance: 1e+09 m is larger than the workspace"),  # ran, every layout rejected
    (("constraints", "required_feasible"), [[100.0, 0.0, 0.0]], "constraints.required_feasible[0]: [100.0, 0.0, 0.0] is outside the workspace box"),
    (("scene",), "meshes", "is a folder, not a file"),
])
def test_a_bad_experiment_value_is_refused_before_the_run_dir_exists(tmp_path, capsys, keys, value, expected):
    experiment = write_experiment(tmp_path, edited(SMALL_EXPERIMENT, keys, value))
    err = _refused(["optimise", experiment, "--out", tmp_path / "run"], capsys, expected, tmp_path, out=tmp_path / "run")
    assert not any(word in err for word in PYDANTIC_WORDS), err


@pytest.mark.parametrize("argv, expected", [
    (["optimise", "x.yaml", "--out", "run", "--budget", "ten"], "mss-layout optimise: error: argument --budget: invalid int value: 'ten' (see mss-layout optimise --help)"),
    (["optimise", "x.yaml", "--out", "run", "--method", "cma"], "argument --method: invalid choice: 'cma'"),
    (["evaluate", "x.yaml", "--out", "o", "--inflate", "abc"], "argument --inflate: invalid float value: 'abc'"),
    (["optimise", "x.yaml", "--out", "run", "--budgett", "3"], "mss-layout: error: unrecognized arguments: --budgett 3"),
    (["frobnicate"], "argument COMMAND: invalid choice: 'frobnicate'"),
])
def test_a_bad_flag_is_refused_in_one_line_without_the_usage(tmp_path, capsys, monkeypatch, argv, expected):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as stop:
        main(argv)
    err = capsys.readouterr().err
    assert stop.value.code == 2 and err.count("\n") == 1 and expected in err and "usage:" not in err, err
    assert not list(tmp_path.iterdir())


def test_a_project_folder_moved_whole_resumes_and_exports_and_a_changed_mesh_is_refused(tmp_path, capsys):
    """Run identity is made of contents, not places: the copy of a project folder (experiment,
    scene, meshes and RUN_DIR) resumes and exports (the scene's absolute path was in the hash). A
    refused resume leaves RUN_DIR byte for byte as it was (it rewrote run.lock)."""
    experiment = write_experiment(tmp_path / "first", edited(SMALL_EXPERIMENT, ("optimiser", "budget"), 2))
    assert main(["optimise", str(experiment), "--out", str(tmp_path / "first" / "run"), "--no-record"]) == 0
    shutil.copytree(tmp_path / "first", tmp_path / "moved")
    shutil.rmtree(tmp_path / "first")
    moved = tmp_path / "moved"
    capsys.readouterr()
    assert main(["optimise", str(moved / "experiment.yaml"), "--out", str(moved / "run"), "--resume", "--no-record"]) == 0
    assert len((moved / "run" / "candidates.csv").read_text().splitlines()) == 1 + 2
    assert main(["export", str(moved / "run"), "--out", str(tmp_path / "bundle"), "--maps", "grid"]) == 0
    assert yaml.safe_load((tmp_path / "bundle" / "scene.yaml").read_text())["name"] == "test-lab"
    assert not (moved / "run" / "run.lock").exists()  # there while a process works in RUN_DIR only
    capsys.readouterr()
    (moved / "meshes" / "block.stl").write_bytes((moved / "meshes" / "block.stl").read_bytes()[:-4] + b"\x01\x00\x00\x00")
    _refused(["optimise", moved / "experiment.yaml", "--out", moved / "run", "--resume"], capsys, "the mesh file of block (its contents)", moved / "run")


CTRL_C_WHILE_PARSING = """
import os, signal, sys
from layout_opt import cli
cli.build_parser = lambda: os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C lands while the command line is read
sys.exit(cli.main(["optimise", "x.yaml", "--out", "run", "--json"]))
"""

CTRL_C_IN_A_CALLBACK = """
import os, signal, sys
from layout_opt import cli

class Dropped:
    def __del__(self):  # Ctrl-C lands in a finaliser, where Python would print and swallow it
        os.kill(os.getpid(), signal.SIGINT)

def run(args, console):
    Dropped()
    return 0

import layout_opt.commands.urdf
layout_opt.commands.urdf.run = run
sys.exit(cli.main(["urdf", "scene.yaml", "-o", "mss.urdf"]))
"""


CTRL_C_SWALLOWED_THEN_A_NAME_ERROR = """
import os, signal, sys
from layout_opt import cli

def run(args, console):
    try:  # as a library's optional import catches BaseException (scipy.ndimage was left half imported)
        os.kill(os.getpid(), signal.SIGINT)
    except BaseException:
        pass
    raise NameError("name '_ndimage_api' is not defined")

import layout_opt.commands.urdf
layout_opt.commands.urdf.run = run
sys.exit(cli.main(["urdf", "scene.yaml", "-o", "mss.urdf"]))
"""


@pytest.mark.parametrize("script, stdout", [
    (CTRL_C_WHILE_PARSING, '"exit_status": 130'), (CTRL_C_IN_A_CALLBACK, ""), (CTRL_C_SWALLOWED_THEN_A_NAME_ERROR, ""),
])
def test_ctrl_c_before_or_around_the_command_exits_130_in_one_line(tmp_path, script, stdout):
    process = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, env=ENV, capture_output=True, text=True, timeout=120,
                             preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    assert process.returncode == 130, process.stderr
    assert process.stderr.count("\n") == 1 and "interrupted" in process.stderr and "Traceback" not in process.stderr, process.stderr
    assert stdout in process.stdout and not list(tmp_path.iterdir())


def test_a_changed_required_point_outside_the_box_names_the_box(tmp_path, capsys):
    experiment = write_experiment(tmp_path, edited(SMALL_EXPERIMENT, ("constraints", "required_feasible"), [[2.0, 2.0, 9.0]]))
    before = folder_digest(tmp_path)
    err = _refused(["optimise", experiment, "--out", tmp_path / "run"], capsys, "[0.0, 0.0, 0.5] to [5.5, 5.0, 3.0]", tmp_path)
    assert "give a D position inside the scene's workspace" in err and folder_digest(tmp_path) == before


ALIAS_BOMB = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{name}: &{name} [{', '.join([f'*{previous}'] * 9)}]\n" for previous, name in zip("abcdefg", "bcdefgh"))


@pytest.mark.parametrize("command", ["evaluate", "optimise"])
def test_a_yaml_alias_bomb_is_refused_without_expanding_it(tmp_path, capsys, command):
    """Nine aliases of nine, eight deep: 43 million values, which hung the depth check."""
    write_scene(tmp_path)
    bomb = tmp_path / "bomb.yaml"
    bomb.write_text(ALIAS_BOMB)
    _refused([command, bomb, "--out", tmp_path / "out"], capsys, ("bomb.yaml: holds more than 1,000,000 values", "aliases"), tmp_path, out=tmp_path / "out")


@pytest.mark.parametrize("command, marker", [("evaluate", "timing.json"), ("compare", "comparison.json")])
def test_an_out_folder_of_something_else_is_refused(tmp_path, capsys, command, marker):
    """evaluate and compare wrote their files into any folder (a RUN_DIR, a bundle, meshes/),
    replacing files of the same name; as export, they now take a new, empty or own folder only."""
    scene = write_scene(tmp_path)
    other = tmp_path / "meshes"
    argv = ["evaluate", scene] if command == "evaluate" else ["compare", scene, scene]
    _refused([*argv, "--out", other], capsys, (f"--out: '{other}' is not empty and holds no", marker), tmp_path)


def test_a_path_beyond_any_lab_is_refused(tmp_path, capsys):
    scene = write_scene(tmp_path)
    path = tmp_path / "path.csv"
    path.write_text("x,y,z\n1e300,1,1.5\n2,2,1.5\n")  # was an OverflowError deep in the check
    _refused(["check-path", scene, path], capsys, "path.csv: line 2, column 'x': 1e+300 m is beyond any lab", tmp_path)
    _refused(["check-path", scene, tmp_path / "meshes"], capsys, "meshes: is a folder, not a file", tmp_path)


def test_an_editor_host_that_cannot_be_served_is_refused(tmp_path, capsys):
    """viser retried such a host port after port, for ever."""
    _refused(["edit", write_scene(tmp_path), "--host", "999.1.1.1"], capsys, ("--host: cannot serve on '999.1.1.1'", "127.0.0.1"), tmp_path)


def test_a_full_disk_names_the_file_that_did_not_fit(tmp_path, capsys, monkeypatch):
    """The OSError of a full disk names no file (it comes from the write, not the open): the
    refusal named none; now the file as it would be in place, not the temporary one."""
    scene = write_scene(tmp_path)
    original = Path.write_bytes

    def full(path, data):
        if path.name.endswith(".stl") or ".stl.tmp-" in path.name:
            raise OSError(28, "No space left on device")
        return original(path, data)

    monkeypatch.setattr(Path, "write_bytes", full)
    err = _refused(["evaluate", scene, "--out", tmp_path / "out", "--maps", "grid"], capsys, "No space left on device", tmp_path, out=tmp_path / "out")
    assert f"{tmp_path / 'out'}/" in err and ".stl:" in err and ".partial-" not in err and ".tmp-" not in err, err


def test_a_full_disk_while_the_journal_is_made_says_so(tmp_path, capsys, monkeypatch):
    """It was 'not a readable mss-layout journal ... use a new RUN_DIR'."""
    import sqlalchemy

    from layout_opt.journal import Journal

    def full(self, storage_url, read_only=False):
        raise sqlalchemy.exc.OperationalError("CREATE TABLE studies", {}, sqlite3.OperationalError("database or disk is full"))

    monkeypatch.setattr(Journal, "_open", full)
    experiment = write_experiment(tmp_path)
    _refused(["optimise", experiment, "--out", tmp_path / "run"], capsys, ("cannot be written (database or disk is full)", "free disk space"),
             tmp_path, out=tmp_path / "run")


def test_bench_refuses_a_json_file_it_could_not_write_before_timing(tmp_path, capsys, monkeypatch):
    """It timed for minutes, then failed to write the figures."""
    import os

    folder = tmp_path / "read-only"
    folder.mkdir()
    monkeypatch.setattr(os, "access", lambda path, mode: not (mode & os.W_OK and Path(path) == folder))
    _refused(["bench", "--quick", "--json", folder / "bench.json"], capsys, (str(folder), "folder is not writable"), tmp_path)


@pytest.mark.parametrize("settings", [{"budget": "x"}, {"seed": 1.5}, {"method": None}, {"workers": True}])
def test_a_hand_edited_run_json_is_refused_by_resume_and_export(tmp_path, capsys, settings):
    """A budget of "x" in run.json was a TypeError in the progress line, after the run started."""
    experiment = write_experiment(tmp_path)
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    (run_dir / "study.db").write_bytes(b"")
    stored = {"method": "cmaes", "budget": 4, "seed": 3, "workers": 1} | settings
    (run_dir / "run.json").write_text(json.dumps({"experiment": str(experiment), "settings": stored, "storage": None}))
    expected = ("run.json: corrupted (TypeError:", "restore it from a copy")
    _refused(["optimise", experiment, "--out", run_dir, "--resume"], capsys, expected, tmp_path)
    _refused(["export", run_dir, "--out", tmp_path / "bundle"], capsys, expected, tmp_path, out=tmp_path / "bundle")


def test_a_run_where_nothing_fits_names_the_constraint(tmp_path, capsys):
    """Every layout breaks the floor (smaller than the block): the run ends with status 1 and
    says which constraint broke how often, not only that none was met."""
    tiny_floor = edited(SMALL_EXPERIMENT, ("constraints", "floor"), {"min": [0.0, 0.0], "max": [0.5, 0.5]})
    experiment = write_experiment(tmp_path, edited(tiny_floor, ("optimiser", "budget"), 1))
    assert main(["optimise", str(experiment), "--out", str(tmp_path / "run"), "--no-record"]) == 1
    out = capsys.readouterr().out
    assert "no candidate met the constraints (" in out and "broke floor" in out and "Traceback" not in out


def test_an_rrd_under_a_file_is_refused_before_the_outputs_are_written(tmp_path, capsys):
    """It was refused after summary.json and the maps were written."""
    scene = write_scene(tmp_path)
    _refused(["evaluate", scene, "--out", tmp_path / "out", "--maps", "grid", "--rrd", scene / "x.rrd"], capsys,
             (f"{scene}: a file, so", "x.rrd"), tmp_path, out=tmp_path / "out")


CTRL_C_IN_THE_SHUTDOWN = """
import atexit, os, signal, sys, time
from layout_opt import cli
atexit.register(lambda: (os.kill(os.getpid(), signal.SIGINT), time.sleep(0.2)))  # as a pool is joined at exit
sys.argv = ["mss-layout", "urdf", "scene.yaml", "-o", "mss.urdf"]
sys.exit(cli.main())
"""


def test_ctrl_c_after_the_command_finished_keeps_its_exit_status(tmp_path):
    """A finished optimise hit by Ctrl-C while Python shut down (its pool joined) died by signal 2
    with no word, its work complete."""
    write_scene(tmp_path)
    process = subprocess.run([sys.executable, "-c", CTRL_C_IN_THE_SHUTDOWN], cwd=tmp_path, env=ENV, capture_output=True, text=True, timeout=120,
                             preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    assert process.returncode == 0 and "Traceback" not in process.stderr, process.stderr
    assert (tmp_path / "mss.urdf").is_file()
