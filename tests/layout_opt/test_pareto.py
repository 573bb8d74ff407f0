"""The trade-off front: its definition, the multi-objective search against an exhaustive grid, pareto.csv, export."""

import copy
import csv
import json

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from layout_opt.cli import main
from layout_opt.design_space import DesignSpace
from layout_opt.experiment import load_experiment
from layout_opt.run_dir import open_run
from layout_opt.objective import objective_volumes
from layout_opt.optimisers import make_optimiser
from layout_opt.pareto import front, hypervolume, nondominated
from layout_opt.run import RunSettings, best_candidate, run_to_end, told
from mss.evaluate import evaluate
from mss.scene import load_scene, save_scene
from tests.layout_opt.conftest import SMALL_EXPERIMENT, Interrupt, optimised_run, stop_after, write_experiment

TRADE_OFF = copy.deepcopy(SMALL_EXPERIMENT) | {"objective": {"kind": "feasible_volume", "trade_off": "relocation"}}
TRADE_OFF["optimiser"] = {"budget": 15, "seed": 1, "workers": 1}  # no method: a trade-off defaults to motpe
IN_MEMORY = "sqlite://"  # a journal without a file: the search as it is, minus the disk's commits

points = st.lists(st.tuples(st.integers(0, 6), st.integers(0, 6)), min_size=1, max_size=25)


@given(points)
def test_nondominated_is_what_no_other_point_dominates(pairs):
    volumes, relocations = (np.array(column, float) for column in zip(*pairs))
    expected = [
        i for i in range(len(pairs))
        if not any((volumes[j] >= volumes[i] and relocations[j] <= relocations[i] and (volumes[j], relocations[j]) != (volumes[i], relocations[i]))
                   or ((volumes[j], relocations[j]) == (volumes[i], relocations[i]) and j < i) for j in range(len(pairs)))
    ]
    kept = nondominated(volumes, relocations)
    assert sorted(kept) == expected
    assert list(relocations[kept]) == sorted(relocations[kept])


@given(points, st.integers(1, 8))
def test_hypervolume_is_the_area_under_the_best_gain_so_far(pairs, reference):
    gains, relocations = (np.array(column, float) - [2.0, 0.0][k] for k, column in enumerate(zip(*pairs)))
    edges = sorted({r for r in relocations if r < reference} | {float(reference)})
    area = 0.0
    for left, right in zip(edges, edges[1:]):  # between breakpoints the best gain reachable is constant
        reachable = gains[relocations <= left]
        area += (right - left) * max(0.0, reachable.max() if len(reachable) else 0.0)
    assert hypervolume(gains, relocations, reference) == pytest.approx(area, abs=1e-12)


@pytest.fixture(scope="module")
def trade_off_file(tmp_path_factory):
    return write_experiment(tmp_path_factory.mktemp("trade_off"), TRADE_OFF)


def _hypervolume(candidates, baseline_volume, reference):
    members = front(candidates)
    return hypervolume([c.volumes["feasible_m3"] - baseline_volume for c in members], [c.relocation_m for c in members], reference)


def test_motpe_reaches_97_percent_of_an_exhaustive_fronts_hypervolume(tmp_path, trade_off_file):
    """A 5 x 5 grid is the reference front; the search has 40 evaluations (experiments/pareto_front.py: 150 against 21 x 21)."""
    experiment, scene = load_experiment(trade_off_file)
    grid = run_to_end(experiment, scene, tmp_path / "grid", RunSettings("exhaustive", 26, 0, 1), storage=IN_MEMORY)
    found = run_to_end(experiment, scene, tmp_path / "motpe", RunSettings("motpe", 40, 0, 1), storage=IN_MEMORY)
    baseline, reference = grid[0].volumes["feasible_m3"], max(c.relocation_m for c in grid)
    assert _hypervolume(found, baseline, reference) >= 0.97 * _hypervolume(grid, baseline, reference) > 0


SHORT = 13  # generation 1: ten random layouts; generation 2: the sampler's model of them


@pytest.fixture(scope="module")
def short_runs(tmp_path_factory, trade_off_file):
    """Each front optimiser for SHORT evaluations, seed 0, one worker."""
    experiment, scene = load_experiment(trade_off_file)
    folder = tmp_path_factory.mktemp("short")
    return {m: run_to_end(experiment, scene, folder / m, RunSettings(m, SHORT, 0, 1), storage=IN_MEMORY) for m in ("motpe", "nsga2")}


@pytest.mark.parametrize("method", ["motpe", "nsga2"])
def test_proposals_depend_on_the_seed_and_the_journal_only(trade_off_file, short_runs, method):
    experiment, scene = load_experiment(trade_off_file)
    candidates = short_runs[method]
    history = told(candidates)
    again = make_optimiser(method, DesignSpace.from_experiment(experiment, scene), 0, SHORT)
    shuffled = list(reversed(history))
    first, second = again.propose(3, history), make_optimiser(method, DesignSpace.from_experiment(experiment, scene), 0, SHORT).propose(3, shuffled)
    assert np.array_equal(first, second)
    assert not np.array_equal(first, make_optimiser(method, DesignSpace.from_experiment(experiment, scene), 1, SHORT).propose(3, history))
    journaled = [c.values for c in candidates if c.generation == 2]  # the budget ends the generation early
    assert journaled == [list(v) for v in again.propose(2, [t for t in history if t.generation < 2])][: len(journaled)] and journaled


def test_same_front_search_whatever_the_workers_and_after_an_interruption(tmp_path, trade_off_file, short_runs):
    experiment, scene = load_experiment(trade_off_file)
    settings = RunSettings("motpe", SHORT, 0, 1)
    reference = short_runs["motpe"]
    pooled = run_to_end(experiment, scene, tmp_path / "two", RunSettings("motpe", SHORT, 0, 2), storage=IN_MEMORY)
    with pytest.raises(Interrupt):
        run_to_end(experiment, scene, tmp_path / "cut", settings, on_finish=stop_after(7))
    resumed = run_to_end(experiment, scene, tmp_path / "cut", settings)
    outcome = lambda run: [(c.id, c.values, c.status, c.volumes, c.relocation_m) for c in run]  # noqa: E731
    assert outcome(pooled) == outcome(reference) == outcome(resumed)


@pytest.fixture(scope="module")
def trade_off_run(tmp_path_factory, trade_off_file):
    return optimised_run(trade_off_file, tmp_path_factory.mktemp("front") / "run")


def test_pareto_csv_is_the_front_of_every_admissible_candidate(trade_off_run):
    assert json.loads((trade_off_run / "run.json").read_text())["settings"]["method"] == "motpe"
    rows = list(csv.DictReader((trade_off_run / "pareto.csv").open()))
    assert list(rows[0]) == ["id", "feasible_m3", "relocation_m", "block.x", "block.y"]
    assert rows[0]["id"] == "0" and float(rows[0]["relocation_m"]) == 0.0  # the baseline meets the constraints here
    assert [float(r["relocation_m"]) for r in rows] == sorted(float(r["relocation_m"]) for r in rows)
    admissible = [r for r in csv.DictReader((trade_off_run / "candidates.csv").open()) if r["status"] == "ok"]
    for row in rows:
        volume, relocation = float(row["feasible_m3"]), float(row["relocation_m"])
        for other in admissible:  # no admissible candidate (row or not) dominates a row
            v, r = float(other["feasible_m3"]), float(other["relocation_m"])
            assert not (v >= volume and r <= relocation and (v, r) != (volume, relocation))
    best = best_candidate(open_run(trade_off_run).candidates)
    assert rows[-1]["id"] == str(best.id)  # best/ stays the largest volume: the front's far end
    assert json.loads((trade_off_run / "best" / "summary.json").read_text())["candidate"] == best.id


def test_every_front_member_re_evaluates_to_its_volume_and_exports(trade_off_run, tmp_path):
    rows = list(csv.DictReader((trade_off_run / "pareto.csv").open()))
    view = open_run(trade_off_run)
    assert len(rows) >= 3
    for row in rows:  # the scene as export writes it, read back and evaluated afresh
        save_scene(view.layout(view.candidates[int(row["id"])]), tmp_path / f"{row['id']}.yaml")
        maps = evaluate(load_scene(tmp_path / f"{row['id']}.yaml"))
        assert objective_volumes(maps, view.experiment.objective.region)["feasible_m3"] == float(row["feasible_m3"])
    middle = rows[len(rows) // 2]["id"]  # not the best: export takes any front member
    out = tmp_path / "bundle"
    assert main(["export", str(trade_off_run), "--candidate", middle, "--out", str(out)]) == 0
    assert json.loads((out / "summary.json").read_text())["volume_m3"]["feasible"] == float(rows[len(rows) // 2]["feasible_m3"])
    report = (out / "report.md").read_text()
    assert "## Trade-off" in report and "![front](front.png)" in report and f"| #{middle} (this layout)" in report
    assert all(f"| #{r['id']}" in report for r in rows)
    assert (out / "front.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_recording_shows_the_front_as_it_grows(trade_off_run):
    """One front image at each candidate id where the front of the candidates so far changed."""
    import rerun as rr

    candidates = open_run(trade_off_run).candidates
    changes = [k for k in range(len(candidates)) if [c.id for c in front(candidates[: k + 1])] != [c.id for c in front(candidates[:k])]]
    logged = []
    for chunk in rr.chunk.RrdReader(str(trade_off_run / "recording.rrd")).stream().to_chunks():
        if chunk.entity_path == "/front" and "candidate" in chunk.timeline_names:
            logged += chunk.to_record_batch().column("candidate").to_pylist()
    assert sorted(logged) == changes and changes[0] == 0
