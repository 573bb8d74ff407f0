"""auto's compass search (obstacles alone): moves to the bounds or onto the constraint in the
way, halving steps, restarts in another basin."""

import copy

import numpy as np

from layout_opt.design_space import DesignSpace
from layout_opt.experiment import load_experiment
from layout_opt.optimisers import Told, make_optimiser
from layout_opt.optimisers.compass import MIN_STEP, propose_compass
from tests.layout_opt.conftest import SMALL_EXPERIMENT, write_experiment

CENTRE = np.array([3.0, 2.5])  # the block of the test scene (1.0 x 0.8 m, yaw 0.4) in x in [1, 4.5], y in [1, 4]
HALF_WIDTH_X = 0.5 * np.cos(0.4) + 0.4 * np.sin(0.4)  # of its footprint


def _auto(tmp_path, keep_out=None):
    data = copy.deepcopy(SMALL_EXPERIMENT)
    if keep_out is not None:
        data["constraints"]["keep_out"] = [keep_out]
    experiment, scene = load_experiment(write_experiment(tmp_path, data))
    space = DesignSpace.from_experiment(experiment, scene)
    return make_optimiser("auto", space, 0, 40, experiment.constraints)


def test_the_first_moves_reach_the_bounds_or_the_constraint_in_the_way(tmp_path):
    optimiser = _auto(tmp_path, keep_out={"min": [4.0, 0.0, 0.0], "max": [5.5, 5.0, 3.0]})
    broken, repaired, *rest = propose_compass(optimiser, 3, {}, [Told(0, 0, CENTRE, "ok", 30.0, 0.0)])
    np.testing.assert_array_equal(broken, [4.5, 2.5])  # x to its upper bound: into the keep-out ...
    assert optimiser.violation(broken).constraint == "keep_out"
    # ... handed over with its repair: on the keep-out's boundary (within the bisection's 1/64 of the move)
    assert optimiser.violation(repaired) is None and repaired[1] == 2.5
    assert 4.0 - HALF_WIDTH_X - (4.5 - 3.0) / 64 <= repaired[0] <= 4.0 - HALF_WIDTH_X
    np.testing.assert_array_equal(rest, [[1.0, 2.5], [3.0, 4.0], [3.0, 1.0]])  # the other moves reach their bounds


def test_a_step_without_gain_halves_and_a_converged_search_restarts_in_another_basin(tmp_path):
    optimiser = _auto(tmp_path)
    space, other = optimiser.space, np.array([1.5, 3.8])  # a worse layout in another basin (0.43 of the x range away)
    history, own = [Told(0, 0, CENTRE, "ok", 30.0, 0.0), Told(1, 0, other, "ok", 29.0, 0.0)], {}
    halvings = int(np.log2(1 / MIN_STEP))
    for generation in range(1, halvings + 3):
        centre, step = (CENTRE, 2.0 ** -(generation - 1)) if generation <= halvings + 1 else (other, 1.0)
        expected = [np.clip(centre + sign * step * (space.high - space.low) * unit, space.low, space.high) for unit in np.eye(2) for sign in (1, -1)]
        proposals = propose_compass(optimiser, generation, own, history)
        np.testing.assert_allclose(proposals, expected, rtol=0, atol=1e-12)
        own[generation] = [Told(len(history) + k, generation, values, "ok", 10.0, 0.0) for k, values in enumerate(proposals)]  # no gain
        history = history + own[generation]
