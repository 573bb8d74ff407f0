import numpy as np
import pytest

from layout_opt.design_space import DesignSpace
from layout_opt.experiment import ExperimentError, load_experiment
from mss.errors import InputFileError
from tests.helpers import edited
from tests.layout_opt.conftest import write_experiment

EXPERIMENT = {
    "scene": "scene.yaml",
    "search": {
        "obstacles": {"block": {"x": [1.0, 4.5], "y": [1.0, 4.0], "yaw": [-3.1416, 3.1416], "z": 0.0}},
        "pulleys": {"p1": {"x": [-0.8, 0.0], "z": [3.3, 3.7]}},
    },
    "constraints": {
        "floor": {"min": [0.0, 0.0], "max": [5.5, 5.0]},
        "clearance": 0.2,
        "keep_out": [{"min": [0.0, 2.0, 0.0], "max": [0.8, 3.0, 2.0]}],
        "required_feasible": [[2.0, 2.0, 1.5], {"obstacle": "block", "offset": [0.0, -0.9, 1.2]}],
    },
    "objective": {"kind": "feasible_volume"},
    "optimiser": {"method": "cmaes", "budget": 30, "seed": 0, "workers": 2},
}


def test_contract_shape_loads_and_maps_to_scenes(tmp_path):
    experiment, scene = load_experiment(write_experiment(tmp_path, EXPERIMENT))
    space = DesignSpace.from_experiment(experiment, scene)
    assert space.names == ["block.x", "block.y", "block.yaw", "p1.x", "p1.z"]
    np.testing.assert_allclose(space.baseline, [3.0, 2.5, 0.4, -0.5, 3.5])
    layout = space.layout([2.0, 3.0, 1.0, -0.7, 3.6])
    assert layout.obstacle("block").pose.xyz == (2.0, 3.0, 0.0)
    assert layout.obstacle("block").pose.rpy == (0.0, 0.0, 1.0)
    assert tuple(layout.mss.pulley_positions[0]) == (-0.7, -0.5, 3.6)
    assert layout.obstacle("table") == scene.obstacle("table")
    np.testing.assert_allclose(space.values_of(layout), [2.0, 3.0, 1.0, -0.7, 3.6])
    np.testing.assert_allclose(space.from_unit(space.to_unit([2.0, 3.0, 1.0, -0.7, 3.6])), [2.0, 3.0, 1.0, -0.7, 3.6])


def test_only_scene_is_required(tmp_path):
    experiment, _ = load_experiment(write_experiment(tmp_path, {"scene": "scene.yaml", "search": {"pulleys": {"p2": {"z": [3.0, 3.8]}}}}))
    assert experiment.optimiser.method == "auto" and experiment.optimiser.budget == 300


@pytest.mark.parametrize(
    "path, value, expected",
    [
        (("search", "obstacles", "block", "x"), [4.5, 1.0], "search.obstacles.block: x: bounds are reversed"),
        (("search", "obstacles", "satelite"), {"x": [0, 1]}, "unknown obstacle name(s): satelite"),
        (("search", "pulleys", "p9"), {"x": [0, 1]}, "unknown pulley name(s): p9 (the scene has: p1, p2, p3, p4)"),
        (("search", "obstacles", "block", "yaww"), [0, 1], "did you mean 'yaw'"),
        (("optimiser", "methd"), "cmaes", "optimiser.methd: unknown key"),
        (("optimiser", "method"), "annealing", "optimiser.method"),
        (("optimiser", "budget"), 0, "optimiser.budget"),
        (("constraints", "required_feasible"), [{"obstacle": "nope", "offset": [0, 0, 0]}], "unknown obstacle 'nope'"),
        (("search",), {"obstacles": {"block": {"x": 2.0}}}, "search: no axis moves"),
        (("scene",), "missing.yaml", "scene: "),
    ],
)
def test_bad_experiments_are_refused_in_one_line(tmp_path, path, value, expected):
    file = write_experiment(tmp_path, edited(EXPERIMENT, path, value))
    with pytest.raises(ExperimentError) as caught:
        load_experiment(file)
    assert expected in str(caught.value) and "\n" not in str(caught.value)
    assert isinstance(caught.value, InputFileError)
