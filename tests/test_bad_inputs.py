"""The catalogue of bad inputs (README, Troubleshooting), each refused in one line through the CLI.

Scene-key refusals are in tests/mss/test_scene.py and tests/layout_opt/test_evaluate_command.py;
experiment refusals in tests/layout_opt/test_experiment.py; here the rest of the catalogue.
"""

import optuna
import pytest
import yaml

from layout_opt.cli import main
from tests.helpers import scene_dict, write_scene
from tests.layout_opt.conftest import write_experiment


def _evaluate(tmp_path, scene, capsys, *extra):
    code = main(["evaluate", str(scene), "--out", str(tmp_path / "out"), *extra])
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
