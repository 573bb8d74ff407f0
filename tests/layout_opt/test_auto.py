"""The default search, auto: admissible proposals, stages, and the run guarantees it keeps."""

import copy
import importlib
import inspect
import pkgutil

import numpy as np
import pytest

from layout_opt import optimisers
from layout_opt.cli import main
from layout_opt.constraints import first_violation
from layout_opt.design_space import DesignSpace
from layout_opt.experiment import load_experiment
from layout_opt.optimisers import METHODS, OPTIMISERS, Optimiser, Told, make_optimiser, optimiser_class
from layout_opt.optimisers.auto import Plan
from layout_opt.optimisers.cma_es import CmaEs
from layout_opt.optimisers.refine import Refine
from layout_opt.run import best_candidate
from tests.layout_opt.conftest import AUTO_EXPERIMENT, outcome, run_in, write_experiment

@pytest.fixture(scope="module")
def auto_file(tmp_path_factory):
    return write_experiment(tmp_path_factory.mktemp("auto"), AUTO_EXPERIMENT)


@pytest.fixture(scope="module")
def auto_run(auto_file):
    return run_in(auto_file.parent / "run", auto_file, method="auto", budget=14)


def _space(experiment_file):
    experiment, scene = load_experiment(experiment_file)
    return experiment, DesignSpace.from_experiment(experiment, scene)


def test_every_evaluated_layout_is_admissible_and_the_budget_counts_evaluations(auto_run, auto_file):
    candidates = auto_run
    experiment, space = _space(auto_file)
    assert sum(c.evaluated for c in candidates) == 14
    for candidate in candidates[1:]:
        broken = first_violation(space.layout(candidate.values), space.movable_obstacles, experiment.constraints)
        if candidate.evaluated:
            assert broken is None and candidate.volumes
        else:
            assert candidate.status == f"rejected:{broken.constraint}" and not candidate.volumes
    assert any(not c.evaluated for c in candidates), "the test should see rejections: tighten the constraints"
    # Every generation but the last evaluates a full set: the rejected draws were replaced.
    plan = Plan.for_space(space, 14)
    generations = sorted({c.generation for c in candidates})
    assert sum(c.evaluated for c in candidates if c.generation == 1) == plan.sample
    for generation in generations[2:-1]:
        assert sum(c.evaluated for c in candidates if c.generation == generation) >= 4


def test_auto_is_the_default_and_finds_as_much_as_cmaes_here(tmp_path, auto_run, auto_file):
    experiment, _ = load_experiment(write_experiment(tmp_path, {k: v for k, v in AUTO_EXPERIMENT.items() if k != "optimiser"}))
    assert experiment.optimiser.method == "auto"
    auto = best_candidate(auto_run)
    cmaes = best_candidate(run_in(tmp_path / "cmaes", auto_file, method="cmaes", budget=14))
    assert auto.volumes["feasible_m3"] >= cmaes.volumes["feasible_m3"]


def test_same_candidates_whatever_the_workers(tmp_path, auto_run, auto_file):
    pooled = run_in(tmp_path / "two", auto_file, method="auto", budget=14, workers=2)
    assert outcome(auto_run) == outcome(pooled)


def test_no_admissible_layout_ends_with_one_line(tmp_path, capsys):
    data = copy.deepcopy(AUTO_EXPERIMENT)
    data["constraints"]["keep_out"] = [{"min": [-1.0, -1.0, 0.0], "max": [7.0, 6.0, 3.0]}]
    path = write_experiment(tmp_path, data)
    assert main(["optimise", str(path), "--out", str(tmp_path / "run"), "--no-record"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no admissible layout found" in err[0] and "keep_out" in err[0] and "constraints" in err[0]


def test_cmaes_goes_on_after_a_generation_cut_short(tmp_path, auto_file):
    _, space = _space(auto_file)
    optimiser = CmaEs(space, 0, 30)
    history = [Told(0, 0, space.baseline, "ok", 30.0, 0.0)]
    for index, values in enumerate(optimiser.propose(1, history)[:3]):  # 3 of the 7, as a budget or a cap leaves it
        history.append(Told(index + 1, 1, values, "rejected:floor", None, 0.5))
    proposals = optimiser.propose(2, history)
    assert len(proposals) == optimiser.generation_size
    # And end to end: a run resumed with a larger budget goes on from its cut-short last generation.
    run_in(tmp_path / "run", auto_file, method="cmaes", budget=5)
    assert sum(c.evaluated for c in run_in(tmp_path / "run", auto_file, method="cmaes", budget=12)) == 12


def test_a_run_of_auto_is_not_extended_by_a_larger_budget(tmp_path, auto_file, capsys):
    run_dir = tmp_path / "run"
    assert main(["optimise", str(auto_file), "--out", str(run_dir), "--budget", "3", "--no-record"]) == 0
    assert main(["optimise", str(auto_file), "--out", str(run_dir), "--budget", "5", "--resume", "--no-record"]) == 2
    assert "auto plans its stages by the budget" in capsys.readouterr().err


def test_every_optimiser_of_the_package_is_named_once_by_its_method():
    """OPTIMISERS (read without importing an optimiser) names each optimiser class that the
    package's modules define, under the class's own name; METHODS are those names (so
    test_optimiser_contract.py, over METHODS, holds every optimiser to the contract)."""
    found = {}
    for module in pkgutil.iter_modules(optimisers.__path__):
        for _, cls in inspect.getmembers(importlib.import_module(f"{optimisers.__name__}.{module.name}"), inspect.isclass):
            if issubclass(cls, Optimiser) and cls is not Optimiser and "name" in vars(cls):
                found[cls.name] = cls
    assert found == {method: optimiser_class(method) for method in OPTIMISERS}
    assert METHODS == tuple(OPTIMISERS)
    with pytest.raises(ValueError, match="choose one of: auto, cmaes"):
        optimiser_class("no_such_method")


def test_pulleys_alone_start_with_refine_then_search(tmp_path):
    data = {"scene": "scene.yaml", "search": {"pulleys": {"p1": {"x": [-1.0, 0.0], "y": [-1.0, 0.0]}}}, "optimiser": {"method": "auto", "budget": 60}}
    _, space = _space(write_experiment(tmp_path, data))
    auto = make_optimiser("auto", space, 0, 60)
    assert Plan.for_space(space, 60).sample == 0
    assert [auto._stage(evaluated) for evaluated in (1, 5, 9)] == ["refine", "refine", "search"]  # two refine generations of 4
    history = [Told(0, 0, space.baseline, "ok", 30.0, 0.0)]
    np.testing.assert_array_equal(auto.propose(1, history), Refine(space, 0, 60).propose(1, history))
