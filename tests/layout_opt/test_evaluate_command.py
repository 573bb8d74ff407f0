"""`mss-layout evaluate` and `urdf` as a user runs them: outputs, determinism, refusals."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest
import trimesh
import yaml

from layout_opt.cli import main
from mss.exact_map import exact_collision_map
from mss.scene import save_scene
from tests.helpers import exact_map_scene, l_shape, scene_dict, write_scene

MAP_STEMS = ["collision_map", "force_map", "infeasible_map"]


def test_evaluate_writes_every_output(tmp_path, scene_file):
    out = tmp_path / "out"
    assert main(["evaluate", str(scene_file), "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary) == {"scene", "scene_sha256", "version", "method", "grid", "volume_m3", "safe_maps", "counts", "blocked_by"}
    assert summary["grid"]["count"] == int(np.prod(summary["grid"]["shape"]))
    assert set(summary["blocked_by"]) == {"block", "table"}
    timing = json.loads((out / "timing.json").read_text())
    assert {"kinematics", "tension", "collision", "meshing"} <= set(timing["seconds"])
    arrays = np.load(out / "maps.npz")
    for key in ["points", "collision_free", "force_feasible", "kinematic_ok", "feasible", "tension_margin", "limiting_cable", "blocking_part", "blocking_obstacle"]:
        assert len(arrays[key]) == summary["grid"]["count"], key
    assert int((~arrays["feasible"]).sum()) == summary["counts"]["infeasible"]
    offset = yaml.safe_load(scene_file.read_text())["mss"]["coupling_offset"]
    for stem in MAP_STEMS:
        at_d = trimesh.load_mesh(out / f"{stem}.stl")
        at_e = trimesh.load_mesh(out / f"{stem}_E.stl")
        assert at_d.is_watertight and at_d.volume > 0, stem
        np.testing.assert_allclose(at_e.bounds, at_d.bounds - [0, 0, offset], atol=1e-5)
    infeasible = trimesh.load_mesh(out / "infeasible_map.stl")
    assert infeasible.contains(arrays["points"][~arrays["feasible"]]).all()  # safe: every infeasible point inside
    for stem, key in zip(MAP_STEMS, ("collision_infeasible", "force_infeasible", "infeasible")):
        assert trimesh.load_mesh(out / f"{stem}.stl").volume == pytest.approx(summary["safe_maps"]["volume_m3"][key], rel=1e-6)
        assert (out / f"{stem}.stl").read_bytes()[:20] == b"mss-layout safe map:"


def test_grid_maps_are_the_grid_surfaces(tmp_path, scene_file):
    out = tmp_path / "out"
    assert main(["evaluate", str(scene_file), "--out", str(out), "--maps", "grid"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert "safe_maps" not in summary
    arrays = np.load(out / "maps.npz")
    infeasible = trimesh.load_mesh(out / "infeasible_map.stl")
    np.testing.assert_array_equal(infeasible.contains(arrays["points"]), ~arrays["feasible"])
    assert b"NOT conservative" in (out / "infeasible_map.stl").read_bytes()[:80]


def test_same_scene_gives_the_same_summary_bytes(tmp_path, scene_file):
    for name in ("a", "b"):
        assert main(["evaluate", str(scene_file), "--out", str(tmp_path / name), "--maps", "grid"]) == 0
    assert (tmp_path / "a" / "summary.json").read_bytes() == (tmp_path / "b" / "summary.json").read_bytes()


def test_reference_method_gives_the_same_volumes(tmp_path, scene_file):
    assert main(["evaluate", str(scene_file), "--out", str(tmp_path / "f"), "--maps", "grid"]) == 0
    assert main(["evaluate", str(scene_file), "--out", str(tmp_path / "r"), "--method", "reference", "--maps", "grid"]) == 0
    fast, reference = (json.loads((tmp_path / n / "summary.json").read_text()) for n in ("f", "r"))
    assert fast["volume_m3"] == reference["volume_m3"] and reference["method"] == "reference"


def test_inflate_grows_the_maps(tmp_path, scene_file):
    assert main(["evaluate", str(scene_file), "--out", str(tmp_path / "plain"), "--maps", "grid"]) == 0
    assert main(["evaluate", str(scene_file), "--out", str(tmp_path / "grown"), "--inflate", "0.05", "--maps", "grid"]) == 0
    plain, grown = (trimesh.load_mesh(tmp_path / n / "collision_map.stl") for n in ("plain", "grown"))
    assert grown.is_watertight and grown.volume > plain.volume


def _bad(data_edit):
    data = scene_dict()
    data_edit(data)
    return data


BAD = [
    (lambda d: d["mss"].pop("cable_diameter"), "mss.cable_diameter: required key is missing"),
    (lambda d: d["mss"].update(cable_diamter=0.02), "did you mean 'cable_diameter'"),
    (lambda d: d["mss"].update(cable_diameter="thick"), "mss.cable_diameter"),
    (lambda d: d["mss"].update(cable_diameter=-0.02), "mss.cable_diameter"),
    (lambda d: d["mss"].update(tension_limits=[900.0, 800.0]), "mss.tension_limits"),
    (lambda d: d["workspace"].update(spacing=[0.25, 0.0, 0.05]), "workspace.spacing"),
    (lambda d: d["workspace"].update(min=[0.0, 0.0, 3.0]), "workspace"),
    (lambda d: d["obstacles"][1].update(name="block"), "duplicate name 'block'"),
    (lambda d: d["obstacles"][0].update(mesh="meshes/nope.stl"), "meshes/nope.stl"),
    (lambda d: d["mss"].update(suspension_force=float("nan")), "mss.suspension_force"),
]


@pytest.mark.parametrize("edit, expected", BAD)
def test_bad_scene_is_refused_before_anything_is_written(tmp_path, edit, expected, capsys):
    scene = write_scene(tmp_path, _bad(edit))
    out = tmp_path / "out"
    assert main(["evaluate", str(scene), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert expected in err and err.count("\n") == 1 and "Traceback" not in err
    assert not out.exists()


def test_refusal_from_the_shell_has_no_traceback(tmp_path):
    scene = write_scene(tmp_path, text="name: x\nmss: {pulleys: [}\n")
    result = subprocess.run(
        [sys.executable, "-m", "layout_opt.cli", "evaluate", str(scene), "--out", str(tmp_path / "o")],
        capture_output=True, text=True, env=os.environ | {"PYTHONPATH": os.getcwd()},
    )
    assert result.returncode == 2 and "malformed YAML" in result.stderr and "Traceback" not in result.stderr
    assert not (tmp_path / "o").exists()


def test_urdf_command(tmp_path, scene_file):
    assert main(["urdf", str(scene_file), "-o", str(tmp_path / "mss.urdf")]) == 0
    assert "<robot" in (tmp_path / "mss.urdf").read_text()
    assert main(["urdf", str(tmp_path / "missing.yaml"), "-o", str(tmp_path / "x.urdf")]) == 2
    assert not (tmp_path / "x.urdf").exists()


def test_evaluate_writes_the_exact_collision_map(tmp_path, capsys):
    """--collision-map exact (the map itself: tests/mss/test_exact_map.py)."""
    l_shape().export(tmp_path / "l_shape.stl")
    scene = exact_map_scene(tmp_path / "l_shape.stl", spacing=0.2)
    scene_file = tmp_path / "scene.yaml"
    save_scene(scene, scene_file)
    out = tmp_path / "out"
    assert main(["evaluate", str(scene_file), "--out", str(out), "--collision-map", "exact", "--maps", "grid"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    keys = list(summary)
    assert keys[keys.index("volume_m3") + 1] == "exact_volume_m3"
    exact = exact_collision_map(scene, workers=1)
    assert summary["exact_volume_m3"]["collision_infeasible"] == pytest.approx(exact.volume, rel=1e-12)
    at_d, at_e = (trimesh.load_mesh(out / f"collision_map{s}.stl") for s in ("", "_E"))
    assert at_d.is_watertight and at_e.is_watertight
    assert at_d.volume == pytest.approx(exact.volume, rel=1e-7)
    np.testing.assert_allclose(at_e.bounds, at_d.bounds - [0, 0, scene.mss.coupling_offset], atol=1e-5)
    assert "exact collision map" in capsys.readouterr().out
    # grid is the default; --inflate applies to grid maps only
    assert main(["evaluate", str(scene_file), "--out", str(tmp_path / "grid"), "--maps", "grid"]) == 0
    assert "exact_volume_m3" not in json.loads((tmp_path / "grid" / "summary.json").read_text())
    assert main(["evaluate", str(scene_file), "--out", str(tmp_path / "x"), "--collision-map", "exact", "--inflate", "0.1", "--maps", "grid"]) == 2
