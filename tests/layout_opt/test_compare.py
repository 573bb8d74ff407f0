"""`mss-layout compare A B`: volumes side by side, the gained and lost maps, run candidates as sides."""

import copy
import json

import numpy as np
import pytest
import trimesh

from layout_opt.cli import main
from mss.evaluate import evaluate
from mss.scene import load_scene
from tests.helpers import scene_dict, write_scene
from tests.layout_opt.conftest import SMALL_EXPERIMENT, write_experiment


@pytest.fixture
def two_scenes(tmp_path):
    a = write_scene(tmp_path / "a")
    moved = scene_dict()
    moved["obstacles"][0]["pose"]["xyz"] = [1.5, 1.5, 0.0]
    return a, write_scene(tmp_path / "b", moved)


def test_volumes_side_by_side_and_the_difference_maps(tmp_path, two_scenes, capsys):
    a, b = two_scenes
    out = tmp_path / "diff"
    assert main(["compare", str(a), str(b), "--out", str(out), "--json"]) == 0
    captured = capsys.readouterr()
    result = json.loads(captured.out)
    maps_a, maps_b = evaluate(load_scene(a)), evaluate(load_scene(b))
    assert result["a"]["volume_m3"] == maps_a.volumes and result["b"]["volume_m3"] == maps_b.volumes
    assert json.loads((out / "comparison.json").read_text()) == {k: v for k, v in result.items() if k not in ("command", "exit_status", "out")}
    gained, lost = maps_b.feasible & ~maps_a.feasible, maps_a.feasible & ~maps_b.feasible
    assert gained.any() and lost.any()
    change = result["gained_feasible"]["volume_m3"] - result["lost_feasible"]["volume_m3"]
    assert change == pytest.approx(maps_b.volumes["feasible"] - maps_a.volumes["feasible"], abs=1e-12)
    for name, mask in (("gained_feasible", gained), ("lost_feasible", lost)):
        mesh = trimesh.load_mesh(out / f"{name}.stl")
        assert mesh.is_watertight and result[name]["points"] == int(mask.sum())
        np.testing.assert_array_equal(mesh.contains(maps_a.points), mask)
    assert (out / "difference.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    lines = captured.err.splitlines()
    assert f"A: scene {a}" in lines and "A [m^3]" in captured.err  # not wrapped, units not read as markup
    assert any(line.startswith("B gains") and line.endswith(f"wrote {out}/") for line in lines)


def test_run_candidates_as_sides(tmp_path, capsys):
    experiment = write_experiment(tmp_path, {**copy.deepcopy(SMALL_EXPERIMENT), "optimiser": {"method": "cmaes", "budget": 3, "seed": 3, "workers": 1}})
    run_dir = tmp_path / "run"
    assert main(["optimise", str(experiment), "--out", str(run_dir), "--no-record"]) == 0
    capsys.readouterr()
    assert main(["compare", f"{run_dir}:0", str(run_dir), "--out", str(tmp_path / "diff"), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    best = json.loads((run_dir / "best" / "summary.json").read_text())
    assert result["a"]["what"] == f"candidate 0 of run {run_dir}" and result["b"]["what"] == f"candidate {best['candidate']} of run {run_dir}"
    assert result["b"]["volume_m3"]["feasible"] == best["volume_m3"]["feasible"]
    assert result["a"]["volume_m3"]["feasible"] == best["baseline_volume_m3"]


def test_refusals(tmp_path, two_scenes, capsys):
    a, _ = two_scenes
    assert main(["compare", str(a), str(tmp_path / "nowhere.yaml"), "--out", str(tmp_path / "d")]) == 2
    assert "B: '" in capsys.readouterr().err
    other = scene_dict()
    other["workspace"]["spacing"] = [0.25, 0.5, 0.25]
    finer = write_scene(tmp_path / "c", other)
    assert main(["compare", str(a), str(finer), "--out", str(tmp_path / "d")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "same grid" in err and not (tmp_path / "d").exists()
