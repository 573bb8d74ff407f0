"""auto with a large budget: independent rounds of the whole chain, then a final chain from the best of all."""

import numpy as np
import pytest

from layout_opt.design_space import DesignSpace
from layout_opt.experiment import load_experiment
from layout_opt.optimisers import Told, make_optimiser
from layout_opt.optimisers.auto import Auto, Plan
from layout_opt.optimisers.rounds import ROUND, ROUNDS_FROM, Round, current_round, independent_rounds, round_seed
from tests.layout_opt.conftest import AUTO_EXPERIMENT, write_experiment

SEED, PER_GENERATION, GENERATIONS = 4, 10, 30  # 30 generations of 10: the first round ends with generation 30


@pytest.fixture(scope="module")
def space_and_constraints(tmp_path_factory):
    experiment, scene = load_experiment(write_experiment(tmp_path_factory.mktemp("rounds"), AUTO_EXPERIMENT))
    return DesignSpace.from_experiment(experiment, scene), experiment.constraints


def first_round(space, volumes: np.ndarray) -> list[Told]:
    """The baseline and 30 generations of 10 evaluated layouts (random, with the given volumes)."""
    rng = np.random.default_rng(0)
    history = [Told(0, 0, space.baseline, "ok", 30.0, 0.0)]
    for k, volume in enumerate(volumes):
        history.append(Told(k + 1, 1 + k // PER_GENERATION, space.from_unit(rng.random(len(space.axes))), "ok", float(volume), 0.0))
    return history


def test_the_rounds_of_a_budget():
    assert independent_rounds(ROUNDS_FROM) == 1 and independent_rounds(2000) == 5 and independent_rounds(4000) == 10
    history = [Told(0, 0, np.zeros(2), "ok", 30.0, 0.0)] + [Told(k + 1, 1 + k // PER_GENERATION, np.zeros(2), "ok", 1.0, 0.0) for k in range(400)]
    assert current_round(900, GENERATIONS, history) == Round(0, 1, ROUND, False)
    assert current_round(900, GENERATIONS + 1, history) == Round(1, GENERATIONS + 1, ROUND, False)
    # rejected proposals do not count: a generation of them leaves the round where it was
    rejected = [c._replace(status="rejected:floor") if c.generation == 3 else c for c in history]
    assert current_round(900, GENERATIONS + 1, rejected) == Round(0, 1, ROUND, False)
    # the final chain has the rest of the budget: 301 evaluated before it (the baseline counted)
    assert current_round(ROUNDS_FROM, GENERATIONS + 1, history) == Round(1, GENERATIONS + 1, ROUNDS_FROM - 301 + 1, True)
    assert current_round(ROUNDS_FROM, GENERATIONS + 5, history).first == GENERATIONS + 1


def test_an_independent_round_starts_afresh_whatever_the_rounds_before_found(space_and_constraints):
    space, constraints = space_and_constraints
    volumes = np.random.default_rng(1).uniform(20, 40, GENERATIONS * PER_GENERATION)
    auto = make_optimiser("auto", space, SEED, 900, constraints)  # two independent rounds, then the final chain
    second = auto.propose(GENERATIONS + 1, first_round(space, volumes))
    assert np.array_equal(second, auto.propose(GENERATIONS + 1, first_round(space, volumes[::-1])))
    # it is a chain of its own: its Sobol sample, from its own seed
    fresh = Auto(space, round_seed(SEED, 1), ROUND, constraints, part="round")
    assert np.array_equal(second, fresh.propose(1, first_round(space, [])))
    first = Auto(space, round_seed(SEED, 0), ROUND, constraints, part="round").propose(1, first_round(space, []))
    assert len(second) >= Plan.for_space(space, ROUND).sample and not np.array_equal(first[:5], second[:5])


def test_the_final_chain_starts_from_the_best_layout_of_all(space_and_constraints):
    space, constraints = space_and_constraints
    volumes = np.random.default_rng(2).uniform(20, 30, GENERATIONS * PER_GENERATION)
    auto = make_optimiser("auto", space, SEED, ROUNDS_FROM, constraints)  # one independent round, then the final chain
    bests = []
    for winner in (40, 250):  # the best layout of all in round 0: candidate 41, then 251
        found = volumes.copy()
        found[winner] = 45.0
        history = first_round(space, found)
        proposals = np.array(auto.propose(GENERATIONS + 1, history))
        assert np.array_equal(proposals, make_optimiser("auto", space, SEED, ROUNDS_FROM, constraints).propose(GENERATIONS + 1, list(history)))
        assert len(proposals) >= auto.generation_size  # no sample: the search from the best
        bests.append((space.to_unit(history[winner + 1].values), space.to_unit(proposals).mean(axis=0)))
    (first_best, first_centre), (second_best, second_centre) = bests
    assert np.linalg.norm(first_centre - first_best) < np.linalg.norm(first_centre - second_best)
    assert np.linalg.norm(second_centre - second_best) < np.linalg.norm(second_centre - first_best)
