"""The run loop: baseline first, budget, rejections, determinism, resume, the best layout."""

import copy
import csv

import numpy as np
import pytest

from layout_opt.cli import main
from layout_opt.evaluation_files import summary as evaluation_summary
from layout_opt.run import best_candidate
from mss.evaluate import evaluate
from mss.scene import load_scene
from tests.layout_opt.conftest import SMALL_EXPERIMENT, Interrupt, outcome, run_in, stop_after, write_experiment


def test_baseline_is_candidate_zero_and_budget_counts_evaluations(tmp_path, experiment_file):
    candidates = run_in(tmp_path / "run", experiment_file, budget=12)
    assert candidates[0].values == [3.0, 2.5] and candidates[0].status == "ok" and candidates[0].generation == 0
    assert sum(c.evaluated for c in candidates) == 12
    scene = load_scene(tmp_path / "scene.yaml")
    assert candidates[0].volumes["feasible_m3"] == evaluate(scene).volumes["feasible"]


def test_rejected_layouts_are_journaled_but_not_counted(tmp_path):
    data = copy.deepcopy(SMALL_EXPERIMENT)
    data["constraints"]["keep_out"] = [{"min": [0.0, 0.0, 0.0], "max": [3.0, 5.0, 3.0]}]
    candidates = run_in(tmp_path / "run", write_experiment(tmp_path, data), budget=8)
    rejected = [c for c in candidates if c.status == "rejected:keep_out"]
    assert rejected and all(not c.volumes for c in rejected)
    assert sum(c.evaluated for c in candidates) == 8
    # The baseline breaks the keep-out box too: evaluated, but it cannot be the best.
    assert candidates[0].status == "infeasible:keep_out" and candidates[0].volumes
    best = best_candidate(candidates)
    assert best is None or best.id != 0


def test_same_candidates_whatever_the_workers(tmp_path, experiment_file):
    alone = run_in(tmp_path / "one", experiment_file, workers=1)
    pooled = run_in(tmp_path / "two", experiment_file, workers=2)
    assert outcome(alone) == outcome(pooled)


def test_resume_after_an_interruption_changes_nothing(tmp_path, experiment_file):
    reference = run_in(tmp_path / "whole", experiment_file)
    with pytest.raises(Interrupt):
        run_in(tmp_path / "cut", experiment_file, on_finish=stop_after(5))
    resumed = run_in(tmp_path / "cut", experiment_file)
    assert outcome(resumed) == outcome(reference)
    assert best_candidate(resumed).id == best_candidate(reference).id


def test_default_optimiser_reaches_99_percent_of_the_exhaustive_optimum(tmp_path, experiment_file):
    exhaustive = run_in(tmp_path / "grid", experiment_file, method="exhaustive", budget=442)
    evaluations = sum(c.evaluated for c in exhaustive)
    assert evaluations == 442  # 21 x 21 grid + baseline
    optimum = best_candidate(exhaustive).volumes["feasible_m3"]
    found = best_candidate(run_in(tmp_path / "cma", experiment_file, budget=evaluations // 10, seed=0))
    assert found.volumes["feasible_m3"] >= 0.99 * optimum


def test_optimise_command_writes_best_and_csv(tmp_path, experiment_file):
    run_dir = tmp_path / "run"
    assert main(["optimise", str(experiment_file), "--out", str(run_dir), "--budget", "6"]) == 0
    rows = list(csv.DictReader((run_dir / "candidates.csv").open()))
    assert [r["id"] for r in rows] == [str(i) for i in range(len(rows))]
    assert list(rows[0]) == ["id", "status", "block.x", "block.y", "feasible_m3", "collision_infeasible_m3", "force_infeasible_m3", "relocation_m", "duration_s", "detail"]
    for row in rows:  # a translation moves every corner alike: the effort is the distance moved
        assert np.isclose(float(row["relocation_m"]), np.hypot(float(row["block.x"]) - 3.0, float(row["block.y"]) - 2.5), rtol=0, atol=1e-12)
    import json

    summary = json.loads((run_dir / "best" / "summary.json").read_text())
    best_row = rows[summary["candidate"]]
    assert summary["volume_m3"]["feasible"] == float(best_row["feasible_m3"])
    assert summary["baseline_volume_m3"] == float(rows[0]["feasible_m3"])
    assert np.isclose(summary["improvement_m3"], float(best_row["feasible_m3"]) - float(rows[0]["feasible_m3"]))
    best_scene = load_scene(run_dir / "best" / "scene.yaml")
    fresh = evaluation_summary(evaluate(best_scene), best_scene.name, run_dir / "best" / "scene.yaml", "fast")
    assert {k: v for k, v in summary.items() if k in fresh} == fresh  # the file as loaded, evaluated afresh
    assert best_scene.obstacle("block").pose.xyz[:2] == (float(best_row["block.x"]), float(best_row["block.y"]))
    assert best_scene.obstacle("table").kind == "box"


def test_run_dir_rules(tmp_path, experiment_file, capsys):
    run_dir = tmp_path / "run"
    assert main(["optimise", str(experiment_file), "--out", str(run_dir), "--budget", "3"]) == 0
    assert main(["optimise", str(experiment_file), "--out", str(run_dir), "--budget", "3"]) == 2
    assert "not empty; pass --resume" in capsys.readouterr().err
    assert main(["optimise", str(experiment_file), "--out", str(run_dir), "--budget", "5", "--resume"]) == 0
    assert len(list(csv.DictReader((run_dir / "candidates.csv").open()))) >= 5
    assert main(["optimise", str(experiment_file), "--out", str(tmp_path / "fresh"), "--budget", "2", "--resume"]) == 0
    assert main(["optimise", str(experiment_file), "--out", str(run_dir), "--budget", "5", "--resume", "--seed", "9"]) == 2
    err = capsys.readouterr().err
    assert "--seed 9: the run in" in err and "was made with seed 3 (run.json)" in err
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    assert main(["optimise", str(experiment_file), "--out", str(foreign), "--resume"]) == 2
    assert "not a run folder" in capsys.readouterr().err


def test_refine_moves_pulleys_within_bounds_and_improves_on_the_baseline(tmp_path):
    data = copy.deepcopy(SMALL_EXPERIMENT)
    data["search"] = {"pulleys": {"p1": {"x": [-0.9, -0.3], "z": [3.2, 3.9]}, "p3": {"x": [5.8, 6.4], "z": [3.2, 3.9]}}}
    candidates = run_in(tmp_path / "run", write_experiment(tmp_path, data), method="refine", budget=5)
    assert [c.generation for c in candidates] == [0, 1, 1, 1, 1]
    values = np.array([c.values for c in candidates[1:]])
    assert ((values >= [-0.9, 3.2, 5.8, 3.2]) & (values <= [-0.3, 3.9, 6.4, 3.9])).all()
    assert len({tuple(v) for v in values}) == 4  # the trust radii give distinct proposals
    assert best_candidate(candidates).volumes["feasible_m3"] > candidates[0].volumes["feasible_m3"]


def test_refine_without_pulley_axes_is_refused(tmp_path, experiment_file, capsys):
    assert main(["optimise", str(experiment_file), "--out", str(tmp_path / "r"), "--method", "refine"]) == 2
    assert "refine moves pulleys only" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()
