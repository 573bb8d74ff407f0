"""The catalogue of bad inputs (README, Troubleshooting), each refused in one line through the CLI.

Scene-key refusals are in tests/mss/test_scene.py and tests/layout_opt/test_evaluate_command.py;
experiment refusals in tests/layout_opt/test_experiment.py; here the rest of the catalogue.
"""

import os
import shutil
import sqlite3
from pathlib import Path

import optuna
import pytest
import trimesh
import yaml

from layout_opt.cli import main
from mss.scene import load_scene
from tests.helpers import folder_digest, scene_dict, write_scene
from tests.layout_opt.conftest import SMALL_EXPERIMENT, write_experiment

PAGE_SIZE = 4096  # bytes: SQLite's default page size, that of the journals here


def _evaluate(tmp_path, scene, capsys, *extra):
    code = main(["evaluate", str(scene), "--out", str(tmp_path / "out"), "--maps", "grid", *extra])  # no map is checked here
    captured = capsys.readouterr()
    return code, captured.err


def _one_line_refusal(code, err, tmp_path, expected):
    assert code == 2, err
    assert expected in err and err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "out").exists()


OBJ_WITH = {
    "nan": "v 0 0 0\nv 1 0 0\nv nan 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n",
    "zero-area": "v 0 0 0\nv 1 0 0\nv 2 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 4 5\n",
}


@pytest.mark.parametrize("problem, expected", [("nan", "NaN"), ("zero-area", "zero-area faces|not watertight")])
def test_degenerate_meshes_are_refused(tmp_path, capsys, problem, expected):
    data = scene_dict()
    data["obstacles"][0]["mesh"] = "meshes/bad.obj"
    scene = write_scene(tmp_path, data)
    (tmp_path / "meshes" / "bad.obj").write_text(OBJ_WITH[problem])
    code, err = _evaluate(tmp_path, scene, capsys)
    assert code == 2 and "meshes/bad.obj" in err and "Traceback" not in err
    assert any(word in err for word in expected.split("|"))


def test_a_mesh_in_millimetres_is_evaluated_with_a_warning(tmp_path, capsys):
    data = scene_dict()
    data["obstacles"][0]["scale"] = 1000.0
    data["obstacles"][0]["pose"]["xyz"] = [3.0, 2.5, -900.0]
    code, err = _evaluate(tmp_path, write_scene(tmp_path, data), capsys)
    assert code == 0 and "warning" in err and "scale: 0.001" in err


def test_a_workspace_above_the_pulleys_is_legal_with_a_warning(tmp_path, capsys):
    data = scene_dict()
    data["workspace"]["max"][2] = 3.75
    code, err = _evaluate(tmp_path, write_scene(tmp_path, data), capsys)
    assert code == 0 and "above pulley" in err and "infeasible" in err


def test_a_grid_larger_than_max_points_names_a_spacing_that_fits(tmp_path, capsys):
    code, err = _evaluate(tmp_path, write_scene(tmp_path), capsys, "--max-points", "500")
    _one_line_refusal(code, err, tmp_path, "workspace.spacing: the grid has 1,452 points")
    suggestion = err.split("at least [")[1].split("]")[0]
    data = scene_dict()
    data["workspace"]["spacing"] = [float(v) for v in suggestion.split(",")]
    code, err = _evaluate(tmp_path, write_scene(tmp_path, data), capsys, "--max-points", "500")
    assert code == 0, err


def test_a_corrupted_journal_is_refused(tmp_path, capsys):
    experiment = write_experiment(tmp_path)
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    (run_dir / "study.db").write_bytes(b"not a database" * 100)
    assert main(["optimise", str(experiment), "--out", str(run_dir), "--resume"]) == 2
    err = capsys.readouterr().err
    assert "not a readable mss-layout journal" in err and "Traceback" not in err


def test_a_foreign_optuna_study_is_refused(tmp_path, capsys):
    experiment = write_experiment(tmp_path)
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    optuna.create_study(storage=f"sqlite:///{run_dir / 'study.db'}", study_name="someone-elses")
    assert main(["optimise", str(experiment), "--out", str(run_dir), "--resume"]) == 2
    assert "holds other Optuna studies (someone-elses)" in capsys.readouterr().err


def test_malformed_experiment_yaml(tmp_path, capsys):
    write_experiment(tmp_path)
    bad = tmp_path / "bad.yaml"
    bad.write_text("scene: scene.yaml\nsearch: {obstacles: [\n")
    assert main(["optimise", str(bad), "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert "malformed YAML" in err and not (tmp_path / "run").exists()


def test_debug_shows_the_traceback(tmp_path):
    data = scene_dict()
    del data["mss"]["pulleys"]
    scene = write_scene(tmp_path, data)
    with pytest.raises(Exception, match="mss.pulleys"):
        main(["--debug", "evaluate", str(scene), "--out", str(tmp_path / "out")])
    assert yaml.safe_load(scene.read_text())["name"] == "test-lab"


# --- refusals found by an adversarial user (issue 18): one line, exit 2, nothing written ---------


def _refused(argv, capsys, expected, *watched, out=None):
    """Run the CLI in-process; assert a one-line refusal naming `expected`, exit 2, no traceback,
    every `watched` folder byte-for-byte as before and `out` (if given) not created."""
    before = folder_digest(*watched)
    code = main([str(a) for a in argv])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    for part in expected if isinstance(expected, tuple) else (expected,):
        assert part in err, err
    assert folder_digest(*watched) == before
    assert out is None or not out.exists()
    return err


def _scene_text(tmp_path, text):
    write_scene(tmp_path)
    path = tmp_path / "scene.yaml"
    path.write_text(text)
    return path


def _evaluate_refused(tmp_path, capsys, scene, expected, *extra):
    return _refused(["evaluate", scene, "--out", tmp_path / "out", *extra], capsys, expected, tmp_path, out=tmp_path / "out")


def test_a_key_given_twice_is_refused_naming_it_and_both_lines(tmp_path, capsys):
    text = yaml.safe_dump(scene_dict(), sort_keys=False).replace("  cable_diameter: 0.02\n", "  cable_diameter: 0.02\n  cable_diameter: 0.5\n")
    _evaluate_refused(tmp_path, capsys, _scene_text(tmp_path, text), ("duplicate key 'cable_diameter'", "line"))


def test_a_duplicate_optimiser_section_is_refused(tmp_path, capsys):
    experiment = write_experiment(tmp_path)
    experiment.write_text(experiment.read_text() + "optimiser: {method: exhaustive, budget: 5}\n")
    _refused(["optimise", experiment, "--out", tmp_path / "run"], capsys, "duplicate key 'optimiser'", tmp_path, out=tmp_path / "run")


@pytest.mark.parametrize("where, name", [("pulley", "p--1"), ("obstacle", "../../ESCAPED"), ("obstacle", "a b"), ("pulley", "-p")])
def test_names_that_would_break_the_urdf_or_escape_a_folder_are_refused(tmp_path, capsys, where, name):
    data = scene_dict()
    (data["mss"]["pulleys"][0] if where == "pulley" else data["obstacles"][1])["name"] = name
    _evaluate_refused(tmp_path, capsys, write_scene(tmp_path, data), (f"'{name}' is not a usable name", "letters, digits"))


def test_a_misspelt_key_is_named_with_the_right_one_not_reported_missing(tmp_path, capsys):
    data = scene_dict()
    data["mss"]["cable_diamter"] = data["mss"].pop("cable_diameter")
    err = _evaluate_refused(tmp_path, capsys, write_scene(tmp_path, data), ("mss.cable_diamter: unknown key", "did you mean 'cable_diameter'"))
    assert "missing" not in err


@pytest.mark.parametrize("keys, value, key_path", [
    (("mss", "suspension_force"), "strong", "mss.suspension_force: 'strong' is text"),
    (("mss", "suspension_force"), [400.0, "x"], "mss.suspension_force[1]:"),
    (("obstacles", 0, "pose", "xyz"), [0.0, 0.0, "a"], "obstacles[0] (block).pose.xyz[2]:"),
])
def test_key_paths_hold_no_pydantic_internals(tmp_path, capsys, keys, value, key_path):
    data = scene_dict()
    node = data
    for key in keys[:-1]:
        node = node[key]
    node[keys[-1]] = value
    err = _evaluate_refused(tmp_path, capsys, write_scene(tmp_path, data), key_path)
    assert not any(word in err for word in ("constrained-float", ".float", "tuple[", "function-"))


def test_an_exponent_without_a_dot_is_a_number_and_a_quoted_one_is_refused_with_a_hint(tmp_path, capsys):
    text = yaml.safe_dump(scene_dict(), sort_keys=False)
    scene = _scene_text(tmp_path, text.replace("cable_diameter: 0.02", "cable_diameter: 2e-2"))
    assert load_scene(scene).mss.cable_diameter == 0.02
    scene.write_text(text.replace("cable_diameter: 0.02", "cable_diameter: '0.02'"))
    _evaluate_refused(tmp_path, capsys, scene, ("mss.cable_diameter: '0.02' is text, not a number", "without quotes"))


MESH_PROBLEMS = {
    "png": (b"\x89PNG\r\n\x1a\n" + bytes(range(256)) * 4, "not a valid STL file (corrupt, or another format)"),
    "corrupt": (b"solid x\n facet normal 0 0 1\n garbage", "not a valid STL file"),
    "empty": (b"", "mesh file is empty (0 bytes)"),
}


@pytest.mark.parametrize("problem", MESH_PROBLEMS)
def test_an_unreadable_mesh_says_what_it_is(tmp_path, capsys, problem):
    scene = write_scene(tmp_path)
    content, expected = MESH_PROBLEMS[problem]
    (tmp_path / "meshes" / "block.stl").write_bytes(content)
    _evaluate_refused(tmp_path, capsys, scene, ("obstacles[0] (block).mesh 'meshes/block.stl'", expected))


def test_a_tiny_scale_is_blamed_on_the_scale(tmp_path, capsys):
    data = scene_dict()
    data["obstacles"][0]["scale"] = 1e-9
    _evaluate_refused(tmp_path, capsys, write_scene(tmp_path, data), ("m across at scale 1e-09", "check its scale"))


def test_a_mesh_symlink_loop_is_refused(tmp_path, capsys):
    scene = write_scene(tmp_path)
    meshes = tmp_path / "meshes"
    (meshes / "block.stl").unlink()
    (meshes / "loop.stl").symlink_to(meshes / "block.stl")
    (meshes / "block.stl").symlink_to(meshes / "loop.stl")
    _evaluate_refused(tmp_path, capsys, scene, ("mesh path is a symlink loop", "meshes/block.stl"))


def test_a_duplicate_obstacle_is_reported_at_obstacles(tmp_path, capsys):
    data = scene_dict()
    data["obstacles"][1]["name"] = "block"
    _evaluate_refused(tmp_path, capsys, write_scene(tmp_path, data), "scene.yaml: obstacles: duplicate name 'block'")


def test_a_cable_thicker_than_the_workspace_is_refused(tmp_path, capsys):
    data = scene_dict()
    data["mss"]["cable_diameter"] = 1e150
    _evaluate_refused(tmp_path, capsys, write_scene(tmp_path, data), ("mss.cable_diameter: 1e+150 m is larger than the workspace", "in metres"))


def test_yaml_nested_too_deep_is_refused(tmp_path, capsys):
    scene = _scene_text(tmp_path, "name: " + "[" * 900 + "]" * 900 + "\n")
    _evaluate_refused(tmp_path, capsys, scene, "nested")


def test_an_unreadable_scene_is_refused(tmp_path, capsys, monkeypatch):
    scene = write_scene(tmp_path)
    original = Path.read_text

    def read_text(path, *args, **kwargs):
        if path == scene:
            raise PermissionError(13, "Permission denied", str(path))
        return original(path, *args, **kwargs)

    monkeypatch.setattr(Path, "read_text", read_text)
    _evaluate_refused(tmp_path, capsys, scene, "scene.yaml: cannot be read (Permission denied)")


@pytest.mark.parametrize("extra, expected", [
    (("--inflate", "inf"), "--inflate: must be a finite length"),
    (("--inflate", "1000"), "--inflate: 1000 m is more than the workspace is long"),
    (("--max-points", "0"), "--max-points: must be at least 1"),
    (("--max-points", "-5"), "--max-points: must be at least 1"),
])
def test_evaluate_limits(tmp_path, capsys, extra, expected):
    _evaluate_refused(tmp_path, capsys, write_scene(tmp_path), expected, *extra)


def test_out_under_a_file_is_refused_for_every_command(tmp_path, capsys):
    scene = write_scene(tmp_path)
    (tmp_path / "file").write_text("x")
    under = tmp_path / "file" / "sub"
    for argv in (["evaluate", scene, "--out", under], ["urdf", scene, "-o", under / "mss.urdf"],
                 ["optimise", write_experiment(tmp_path), "--out", under]):
        _refused(argv, capsys, "file", tmp_path)  # refused before any evaluation
    err = _refused(["urdf", scene, "-o", under / "mss.urdf"], capsys, (f"{tmp_path / 'file'}: a file", "mss.urdf"), tmp_path)
    assert ".tmp-" not in err
    _refused(["urdf", scene, "-o", tmp_path], capsys, ("is a folder", "mss.urdf"), tmp_path)


def test_a_full_disk_while_evaluating_leaves_the_old_outputs_whole(tmp_path, capsys, monkeypatch):
    scene = write_scene(tmp_path)
    assert main(["evaluate", str(scene), "--out", str(tmp_path / "out"), "--maps", "grid"]) == 0
    capsys.readouterr()
    import layout_opt.evaluation_files

    def full(path, content):
        raise OSError(28, "No space left on device", str(path))

    monkeypatch.setattr(layout_opt.evaluation_files, "write_atomic", full)
    data = scene_dict()
    data["obstacles"][1]["pose"]["xyz"] = [2.0, 4.0, 0.45]  # new maps, had they been written
    scene.write_text(yaml.safe_dump(data, sort_keys=False))
    _refused(["evaluate", scene, "--out", tmp_path / "out", "--maps", "grid"], capsys, "No space left on device", tmp_path)
    _refused(["evaluate", scene, "--out", tmp_path / "new" / "out", "--maps", "grid"], capsys, "No space left on device", tmp_path, out=tmp_path / "new")


@pytest.mark.parametrize("extra, expected", [
    (("--workers", "10000"), "--workers 10000: more than 4 worker processes per core"),
    (("--seed", str(2**32)), "--seed 4294967296: must be below 2^32"),
    (("--method", "exhaustive", "--budget", "1000000000"), "--budget 1000000000: an exhaustive grid"),
    (("--max-points", "0"), "--max-points: must be at least 1"),
    (("--storage", "mysql://nobody@localhost/db"), "database driver is not installed"),
    (("--storage", "not a url"), "not a database URL"),
    (("--executor", "dask", "--scheduler", "not a url"), "--scheduler 'not a url': not a scheduler address"),
])
def test_optimise_limits_are_refused_before_the_run_dir_exists(tmp_path, capsys, extra, expected):
    experiment = write_experiment(tmp_path)
    _refused(["optimise", experiment, "--out", tmp_path / "run", *extra], capsys, expected, tmp_path, out=tmp_path / "run")


def test_a_refusal_after_the_run_dir_was_made_leaves_none_behind(tmp_path, capsys):
    experiment = write_experiment(tmp_path)
    foreign = tmp_path / "foreign.db"
    with sqlite3.connect(foreign) as db:
        db.execute("CREATE TABLE accounts (id INTEGER)")
    _refused(["optimise", experiment, "--out", tmp_path / "run", "--storage", f"sqlite:///{foreign}"], capsys,
             "a database of another program (tables: accounts)", tmp_path, out=tmp_path / "run")


def test_a_csv_field_over_the_csv_limit_is_refused(tmp_path, capsys):
    scene = write_scene(tmp_path)
    path = tmp_path / "path.csv"
    path.write_text("x,y,z\n" + "1" * 200_000 + ",2,1\n2,2,1\n")
    _refused(["check-path", scene, path], capsys, ("path.csv: line", "not a readable CSV row"), tmp_path)


@pytest.mark.parametrize("extra, expected", [
    (("--max-points", "0"), "--max-points: must be at least 1"),
    (("--max-points", "1000"), "workspace.spacing: the grid has 24,633 points, more than --max-points 1,000"),
    (("--json", "."), "--json: '.' must be a file path"),
])
def test_bench_limits(tmp_path, capsys, extra, expected):
    _refused(["bench", "--quick", *extra], capsys, expected, tmp_path)


def test_a_mesh_is_read_once_per_loaded_scene_whoever_asks(tmp_path, monkeypatch):
    """The scene keeps its mesh bodies (no cache of files): its copies at other poses share them,
    and a scene loaded again reads the file again."""
    import trimesh

    from layout_opt.experiment import load_experiment

    reads = []
    original = trimesh.load_mesh
    monkeypatch.setattr(trimesh, "load_mesh", lambda *args, **kwargs: reads.append(args[0]) or original(*args, **kwargs))
    experiment = write_experiment(tmp_path)
    scene = load_scene(tmp_path / "scene.yaml")
    moved = scene.with_obstacle_pose("block", (1.0, 1.0, 0.0), (0.0, 0.0, 0.5))
    scene.obstacle("block").world_mesh()
    assert moved.obstacle("block").shape.body is scene.obstacle("block").mesh_body
    assert len(reads) == 1
    load_experiment(experiment)
    assert len(reads) == 2


def test_optimise_parses_each_mesh_file_once_and_hashes_the_bytes_it_read(tmp_path, monkeypatch):
    """The run's identity hashes the bytes the mesh was loaded from, and best/scene.yaml, read back
    to check it, gets the run's mesh body (its bytes compared) instead of parsing the file again."""
    import hashlib
    import pathlib

    import trimesh

    parses, reads = [], []
    original_load, original_read = trimesh.load_mesh, pathlib.Path.read_bytes
    monkeypatch.setattr(trimesh, "load_mesh", lambda *args, **kwargs: parses.append(kwargs.get("file_type")) or original_load(*args, **kwargs))
    monkeypatch.setattr(pathlib.Path, "read_bytes", lambda self: reads.append(self.name) or original_read(self))
    experiment = write_experiment(tmp_path, SMALL_EXPERIMENT | {"optimiser": SMALL_EXPERIMENT["optimiser"] | {"budget": 3}})
    assert main(["optimise", str(experiment), "--out", str(tmp_path / "run"), "--no-record"]) == 0
    assert parses == ["stl"]
    assert reads.count("block.stl") == 2  # loaded once; read again by the check of best/scene.yaml
    from layout_opt.run import mesh_hashes

    scene = load_scene(tmp_path / "scene.yaml")
    assert mesh_hashes(scene) == {"block": hashlib.sha256(original_read(tmp_path / "meshes" / "block.stl")).hexdigest()}
    again = load_scene(tmp_path / "run" / "best" / "scene.yaml", known=scene.mesh_bodies())
    assert again.obstacle("block").mesh_body is scene.obstacle("block").mesh_body and len(parses) == 2


def test_a_changed_mesh_file_is_parsed_even_when_a_body_is_known(tmp_path):
    scene = load_scene(write_scene(tmp_path))
    mesh_file = tmp_path / "meshes" / "block.stl"
    trimesh.creation.box(extents=[1.0, 0.8, 1.7]).export(mesh_file)
    again = load_scene(tmp_path / "scene.yaml", known=scene.mesh_bodies())
    assert again.obstacle("block").mesh_body is not scene.obstacle("block").mesh_body
    assert again.obstacle("block").mesh_body.mesh.extents[2] == pytest.approx(1.7)


def test_a_large_mesh_file_shows_its_load_steps(tmp_path, capsys, monkeypatch):
    """A mesh file above LARGE_MESH_BYTES (lowered here to the test block's size) reports each
    load step as it goes, in the plain progress lines of a log."""
    import mss.meshes

    monkeypatch.setattr(mss.meshes, "LARGE_MESH_BYTES", 100)
    scene_path = write_scene(tmp_path)
    path = tmp_path / "path.csv"
    path.write_text("x,y,z\n1.0,1.0,1.0\n1.5,1.0,1.0\n")
    assert main(["check-path", str(scene_path), str(path), "--json"]) == 0
    err = capsys.readouterr().err.splitlines()
    steps = [line for line in err if line.startswith("mesh block.stl")]
    assert steps[0].startswith("mesh block.stl (0 MB): 0/6 steps") and steps[-1].startswith("mesh block.stl (0 MB): 6/6 steps (100%)")
    assert err[-1].startswith("OK:")
    monkeypatch.setattr(mss.meshes, "LARGE_MESH_BYTES", 10**12)
    assert main(["check-path", str(scene_path), str(path), "--json"]) == 0
    assert "mesh block.stl" not in capsys.readouterr().err


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory) -> Path:
    """A small finished run (4 candidates), to be copied by each test that damages it."""
    folder = tmp_path_factory.mktemp("finished")
    experiment = write_experiment(folder, SMALL_EXPERIMENT | {"optimiser": SMALL_EXPERIMENT["optimiser"] | {"budget": 4}})
    assert main(["optimise", str(experiment), "--out", str(folder / "run"), "--no-record"]) == 0
    return folder / "run"


@pytest.mark.parametrize("page", [10, 20])  # page 20: one that a resume and an export read past unnoticed before
def test_a_journal_with_one_damaged_page_is_refused_by_export_and_resume(finished_run, tmp_path, capsys, page):
    run_dir = tmp_path / "run"
    shutil.copytree(finished_run, run_dir)
    journal = bytearray((run_dir / "study.db").read_bytes())
    assert len(journal) > (page + 1) * PAGE_SIZE
    journal[page * PAGE_SIZE:(page + 1) * PAGE_SIZE] = b"\xa5" * PAGE_SIZE
    (run_dir / "study.db").write_bytes(bytes(journal))
    experiment = finished_run.parent / "experiment.yaml"
    _refused(["export", run_dir, "--out", tmp_path / "bundle"], capsys, ("study.db", "journal"), run_dir, out=tmp_path / "bundle")
    _refused(["optimise", experiment, "--out", run_dir, "--resume", "--budget", "6"], capsys, ("study.db", "journal"), run_dir)


def test_a_read_only_run_dir_is_exported_and_refused_for_resume(finished_run, tmp_path, capsys, monkeypatch):
    run_dir = tmp_path / "run"
    shutil.copytree(finished_run, run_dir)
    paths = [run_dir, *run_dir.rglob("*")]
    for path in paths:
        path.chmod(path.stat().st_mode & ~0o222)
    if os.geteuid() == 0:  # root writes anyway: make the check see what a read-only mount shows
        monkeypatch.setattr(os, "access", lambda path, mode: not (mode & os.W_OK and Path(path).is_relative_to(run_dir)))
    try:
        before = folder_digest(run_dir)
        assert main(["export", str(run_dir), "--out", str(tmp_path / "bundle"), "--maps", "grid"]) == 0
        assert folder_digest(run_dir) == before and (tmp_path / "bundle" / "summary.json").is_file()
        capsys.readouterr()
        experiment = finished_run.parent / "experiment.yaml"
        err = _refused(["optimise", experiment, "--out", run_dir, "--resume", "--budget", "6"], capsys, ("is read-only", "copy the folder"), run_dir)
        assert "extending" not in err
    finally:
        for path in paths:
            path.chmod(path.stat().st_mode | 0o200)
