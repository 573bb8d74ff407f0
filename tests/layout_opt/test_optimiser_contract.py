"""The contract every optimiser in METHODS keeps (`layout_opt.optimisers.base`), in the manner of
Optuna's sampler test case: the same seed and history give the same proposals, proposals lie in
the design space's bounds, a generation hands over the generation size, and proposing has no
side effects (on the history, the space, the global random generators, the disk or the
optimiser itself)."""

import os
import random

import numpy as np
import pytest

from layout_opt.constraints import first_violation
from layout_opt.design_space import DesignSpace
from layout_opt.experiment import load_experiment
from layout_opt.optimisers import METHODS, Told, make_optimiser
from layout_opt.optimisers.auto import Plan
from tests.layout_opt.conftest import AUTO_EXPERIMENT, write_experiment

BUDGET, SEED = 30, 7  # auto: generation 1 samples, generation 2 searches


@pytest.fixture(scope="module")
def space_and_constraints(tmp_path_factory):
    experiment, scene = load_experiment(write_experiment(tmp_path_factory.mktemp("contract"), AUTO_EXPERIMENT))
    return DesignSpace.from_experiment(experiment, scene), experiment.constraints


def told(space, constraints, generation, proposals, history, rng) -> list[Told]:
    """The proposals as the run loop journals them: rejected if they break a constraint, else a volume."""
    finished = []
    for values in proposals:
        broken = first_violation(space.layout(values), space.movable_obstacles, constraints)
        if broken is None:
            finished.append(Told(len(history) + len(finished), generation, values, "ok", float(rng.uniform(20, 40)), 0.0))
        else:
            finished.append(Told(len(history) + len(finished), generation, values, f"rejected:{broken.constraint}", None, 0.5))
    return finished


def expected_size(optimiser, generation: int) -> int:
    """What a generation hands over for evaluation: auto's first is its sample (Plan)."""
    return Plan.for_space(optimiser.space, optimiser.budget).sample if optimiser.name == "auto" and generation == 1 else optimiser.generation_size


def snapshot(space, history) -> dict:
    """What proposing must leave as it was: the space's bounds and baseline, the history, the global generators."""
    return {"space": [space.low.copy(), space.high.copy(), space.baseline.copy()], "values": [t.values.copy() for t in history],
            "rest": [t[:2] + t[3:] for t in history], "numpy": str(np.random.get_state()), "random": random.getstate()}


def assert_unchanged(before: dict, after: dict):
    for first, second in zip(before["space"] + before["values"], after["space"] + after["values"], strict=True):
        np.testing.assert_array_equal(first, second)
    assert [before[k] for k in ("rest", "numpy", "random")] == [after[k] for k in ("rest", "numpy", "random")]


@pytest.mark.parametrize("method", METHODS)
def test_optimiser_contract(method, space_and_constraints, tmp_path, monkeypatch):
    space, constraints = space_and_constraints
    monkeypatch.chdir(tmp_path)
    rng = np.random.default_rng(5)
    history = [Told(0, 0, space.baseline, "ok", 30.0, 0.0)]
    optimiser = make_optimiser(method, space, SEED, BUDGET, constraints)
    checks = optimiser.constraints is not None  # it repairs broken draws itself
    first_generation = None
    for generation in (1,) if method == "refine" else (1, 2):  # refine: IPOPT solves are slow
        before = snapshot(space, history)
        proposals = optimiser.propose(generation, history)
        assert_unchanged(before, snapshot(space, history))
        # same seed and history, same proposals: a fresh optimiser, a copy of the history
        again = make_optimiser(method, space, SEED, BUDGET, constraints).propose(generation, list(history))
        assert len(proposals) > 0 and np.array_equal(np.array(proposals), np.array(again))
        assert ((np.array(proposals) >= space.low) & (np.array(proposals) <= space.high)).all()
        finished = told(space, constraints, generation, proposals, history, rng)
        admissible = sum(t.status == "ok" for t in finished)
        if checks:  # the generation size in admissible layouts, at most one broken draw before each
            assert admissible == expected_size(optimiser, generation) >= len(finished) - admissible
        else:
            assert len(proposals) == optimiser.generation_size
        first_generation = first_generation if first_generation is not None else (list(history), proposals)
        history += finished
    # the optimiser kept nothing: asked again for generation 1, it proposes what it did
    earlier, proposals = first_generation
    assert np.array_equal(np.array(optimiser.propose(1, earlier)), np.array(proposals))
    assert os.listdir(tmp_path) == []  # and it wrote nothing
