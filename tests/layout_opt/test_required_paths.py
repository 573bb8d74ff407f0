"""Required paths: refused when unusable; a layout that breaks one never counts; the search keeps it."""

import copy
import csv

import numpy as np
import pytest
import yaml

from layout_opt.cli import main
from layout_opt.experiment import load_experiment
from layout_opt.run_dir import open_run
from layout_opt.run import RunSettings, best_candidate, run_to_end
from mss.path_check import check_path
from tests.layout_opt.conftest import SMALL_EXPERIMENT, write_experiment

# The unconstrained best of SMALL_EXPERIMENT on a 5 x 5 grid puts the block at (1.0, 4.0); this
# path of D crosses that spot 1.4 m up (through the block there) and is feasible in the baseline.
PLANTED = [[0.0, 4.0, 1.4], [1.0, 4.0, 1.4], [2.0, 4.0, 1.4]]
GRID_BUDGET = 26  # 5 x 5 grid + the baseline


def _write_path(folder, rows, header="x,y,z"):
    (folder / "paths").mkdir(exist_ok=True)
    path = folder / "paths" / "campaign.csv"
    path.write_text(header + "\n" + "".join(",".join(f"{v:g}" for v in row) + "\n" for row in rows))
    return path


def _experiment(tmp_path, required_paths):
    data = copy.deepcopy(SMALL_EXPERIMENT)
    data["constraints"]["required_paths"] = required_paths
    return write_experiment(tmp_path, data)


def _grid_run(experiment_file, run_dir):
    experiment, scene = load_experiment(experiment_file)
    return run_to_end(experiment, scene, run_dir, RunSettings("exhaustive", GRID_BUDGET, 0, 1))


def test_the_search_keeps_a_planted_path_that_the_unconstrained_best_breaks(tmp_path):
    free = _grid_run(write_experiment(tmp_path), tmp_path / "free")
    free_best = best_candidate(free)
    assert free_best.values == [1.0, 4.0]

    _write_path(tmp_path, PLANTED)
    experiment_file = _experiment(tmp_path, [{"file": "paths/campaign.csv", "point": "D"}])
    run_dir = tmp_path / "kept"  # as a user would: optimise, then check-path on best/scene.yaml
    assert main(["optimise", str(experiment_file), "--out", str(run_dir), "--method", "exhaustive", "--budget", str(GRID_BUDGET), "--no-record"]) == 0
    view = open_run(run_dir)
    kept = view.candidates
    assert not check_path(view.layout(free_best), PLANTED).feasible  # the planted path is broken there
    assert [c.values for c in kept] == [c.values for c in free]  # the same proposals: exhaustive ignores scores
    broken = [c for c in kept if c.status == "infeasible:required_path"]
    assert free_best.id in [c.id for c in broken] and not any(c.volumes for c in broken)
    assert all(c.detail.startswith("paths/campaign.csv: move ") for c in broken)
    for c in kept:  # every evaluated candidate was checked: ok exactly where the path is feasible
        if c.evaluated:
            assert (c.status == "ok") == check_path(view.layout(c), PLANTED).feasible
    best = best_candidate(kept)
    assert best is not None and best.id != free_best.id
    assert best.volumes["feasible_m3"] == max(c.volumes["feasible_m3"] for c in free if c.status == "ok" and c.id not in {b.id for b in broken})
    assert main(["check-path", str(run_dir / "best" / "scene.yaml"), str(tmp_path / "paths" / "campaign.csv"), "--point", "D"]) == 0
    rows = list(csv.DictReader((run_dir / "candidates.csv").open()))
    assert {r["detail"] for r in rows if r["status"] == "infeasible:required_path"} == {c.detail for c in broken}


def test_point_e_is_the_default_and_is_lifted_by_the_coupling_offset(tmp_path):
    e_rows = np.array(PLANTED) - [0.0, 0.0, 0.35]
    _write_path(tmp_path, e_rows)
    experiment, _ = load_experiment(_experiment(tmp_path, ["paths/campaign.csv"]))
    assert np.allclose(experiment.paths[0].points, PLANTED) and experiment.paths[0].lines == (2, 3, 4)


@pytest.mark.parametrize("entry, rows, header, expected", [
    ("paths/missing.csv", PLANTED, "x,y,z", "constraints.required_paths[0]: paths/missing.csv: file not found"),
    ("paths/campaign.csv", PLANTED, "x,y,q", "constraints.required_paths[0]: paths/campaign.csv: line 1 (header): unknown column 'q'"),
    ({"file": "paths/campaign.csv", "point": "D"}, [[0.0, 4.0, 1.4], [9.0, 4.0, 1.4]], "x,y,z", "paths/campaign.csv: line 3: D at (9, 4, 1.4) lies outside the workspace"),
    ({"file": "paths/campaign.csv", "point": "F"}, PLANTED, "x,y,z", "constraints.required_paths[0]"),
])
def test_unusable_required_paths_are_refused_in_one_line(tmp_path, capsys, entry, rows, header, expected):
    _write_path(tmp_path, rows, header)
    experiment_file = _experiment(tmp_path, [entry])
    assert main(["optimise", str(experiment_file), "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert expected in err and str(experiment_file) in err and err.count("\n") == 1
    assert not (tmp_path / "run").exists()


def test_an_unknown_trade_off_is_refused_in_one_line(tmp_path, capsys):
    data = copy.deepcopy(SMALL_EXPERIMENT)
    data["objective"] = {"kind": "feasible_volume", "trade_off": "cost"}
    experiment_file = write_experiment(tmp_path, data)
    assert main(["optimise", str(experiment_file), "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert "objective.trade_off" in err and "relocation" in err and err.count("\n") == 1
    assert yaml.safe_load(experiment_file.read_text())["objective"]["trade_off"] == "cost"
