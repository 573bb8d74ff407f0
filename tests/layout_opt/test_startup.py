"""Fast start-up: help and the refusals of bad input return before the evaluator stack is imported."""

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from layout_opt.cli import build_parser
from tests.helpers import scene_dict, write_scene
from tests.layout_opt.conftest import write_experiment

# Top-level packages of the evaluator and search stack that none of these cases may import.
HEAVY = ("fcl", "trimesh", "cvxpy", "clarabel", "casadi", "rerun", "optuna", "dask", "distributed",
         "manifold3d", "scipy", "embreex", "skimage", "matplotlib", "sqlalchemy", "viser")

# One fresh interpreter runs every case through the command line in turn and prints, per case, its
# exit status and the heavy packages imported so far (the last line of stdout).
DRIVER = """
import json, sys
from layout_opt.cli import main
heavy, report = set(json.loads(sys.argv[1])), []
for argv in json.loads(sys.argv[2]):
    try:
        status = main(argv)
    except SystemExit as stop:
        status = stop.code
    report.append([status, sorted({name.split(".")[0] for name in sys.modules} & heavy)])
print(json.dumps(report))
"""


def refusals(tmp_path) -> list[list[str]]:
    """Command lines with bad input, each refused (exit 2) before any mesh is read."""
    bad_yaml = tmp_path / "bad_yaml.yaml"
    bad_yaml.write_text("name: lab\nmss: [\n")
    misspelt = scene_dict()
    misspelt["workspace"]["spacnig"] = misspelt["workspace"].pop("spacing")
    missing_mesh = scene_dict()
    missing_mesh["obstacles"][0]["mesh"] = "meshes/no_such_file.stl"
    (tmp_path / "misspelt").mkdir()
    (tmp_path / "missing_mesh").mkdir()
    misspelt_scene = write_scene(tmp_path / "misspelt", misspelt)
    missing_mesh_scene = write_scene(tmp_path / "missing_mesh", missing_mesh)
    experiment = write_experiment(tmp_path / "experiment")
    data = yaml.safe_load(experiment.read_text())
    data["serach"] = data.pop("search")
    experiment.write_text(yaml.safe_dump(data))
    out, missing = str(tmp_path / "out"), str(tmp_path / "no_such_file.yaml")
    return [
        ["evaluate", str(bad_yaml), "--out", out],
        ["evaluate", str(misspelt_scene), "--out", out],
        ["evaluate", str(missing_mesh_scene), "--out", out],
        ["evaluate", missing, "--out", out],
        ["urdf", missing, "-o", str(tmp_path / "mss.urdf")],
        ["check-path", missing, str(tmp_path / "path.csv")],
        ["check-path", str(misspelt_scene), str(bad_yaml)],  # the path file is read first
        ["bench", missing],
        ["edit", missing],
        ["export", str(tmp_path / "no_such_run"), "--out", out],
        ["export", str(tmp_path / "experiment"), "--out", out],  # a folder, but no run.json
        ["optimise", str(experiment), "--out", out],
        ["optimise", missing, "--out", out],
        ["compare", str(misspelt_scene), missing, "--out", out],
    ]


def test_help_and_refusals_import_no_evaluator_stack(tmp_path):
    commands = build_parser()._subparsers._group_actions[0].choices
    helps = [["--help"]] + [[command, "--help"] for command in commands]
    cases = helps + refusals(tmp_path)
    finished = subprocess.run(
        [sys.executable, "-c", DRIVER, json.dumps(HEAVY), json.dumps(cases)], capture_output=True,
        text=True, env=os.environ | {"PYTHONPATH": os.getcwd()}, timeout=120, cwd=tmp_path,
    )
    assert finished.returncode == 0, finished.stderr
    report = json.loads(finished.stdout.splitlines()[-1])
    assert len(commands) >= 6
    assert [status for status, _ in report] == [0] * len(helps) + [2] * (len(cases) - len(helps))
    assert {" ".join(case[:2]): heavy for case, (_, heavy) in zip(cases, report) if heavy} == {}
    assert not (tmp_path / "out").exists()  # refused before anything was written


def test_lazy_exports_and_shape_keys_match_the_modules_they_stand_for():
    import importlib

    import mss
    from mss import evaluate, safe_maps, scene, shapes

    for name in mss.__all__:  # each export is the object of its module, also after that module is imported
        module, attribute = mss._WHERE[name]
        assert getattr(mss, name) is getattr(importlib.import_module(f"mss.{module}"), attribute)
    assert mss.evaluate_scene is evaluate.evaluate and mss.build_safe_maps is safe_maps.safe_maps
    assert {"load_scene", "Evaluator", "evaluate_scene", "build_urdf"} <= set(mss.__all__)
    with pytest.raises(AttributeError, match="no attribute 'no_such_name'"):
        mss.no_such_name
    assert scene.SHAPE_KEYS == tuple(shapes.SHAPES)  # the file's keys, in the shapes' order


def test_layout_opt_imports_mss_not_its_modules():
    import layout_opt
    import mss

    imported = {}
    for path in Path(layout_opt.__file__).parent.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level == 0 and (node.module or "").split(".")[0] == "mss":
                imported.setdefault(node.module, set()).update(alias.name for alias in node.names)
            assert not (isinstance(node, ast.Import) and any(a.name.startswith("mss.") for a in node.names)), path
    assert set(imported) == {"mss"}
    assert imported["mss"] <= set(mss.__all__)
