"""Fixtures and factories for the search: small experiments over the coarse test scene, runs
of them (in process and through the command line), and an interruption at a chosen candidate."""

from pathlib import Path

import pytest
import yaml

from layout_opt.cli import main
from layout_opt.experiment import load_experiment
from layout_opt.run import RunSettings, run_to_end
from tests.helpers import write_scene

SMALL_EXPERIMENT = {
    "scene": "scene.yaml",
    "search": {"obstacles": {"block": {"x": [1.0, 4.5], "y": [1.0, 4.0]}}},
    "constraints": {"floor": {"min": [0.0, 0.0], "max": [5.5, 5.0]}},
    "optimiser": {"method": "cmaes", "budget": 12, "seed": 3, "workers": 1},
}

# An obstacle and a pulley moving, with rejections likely (floor, clearance): for review and export.
MOVING_EXPERIMENT = {
    "scene": "scene.yaml",
    "search": {
        "obstacles": {"block": {"x": [0.0, 5.5], "y": [1.0, 4.0], "yaw": [-1.5, 1.5]}},
        "pulleys": {"p1": {"z": [3.3, 3.7]}},
    },
    "constraints": {"floor": {"min": [1.0, 0.0], "max": [5.5, 5.0]}, "clearance": 0.1},
    "optimiser": {"method": "cmaes", "budget": 7, "seed": 0, "workers": 1},
}

# The default search (auto) on MOVING_EXPERIMENT's space: every stage within a budget of 14.
AUTO_EXPERIMENT = MOVING_EXPERIMENT | {"optimiser": {"method": "auto", "budget": 14, "seed": 0, "workers": 1}}


def write_experiment(folder: Path, data: dict | None = None) -> Path:
    write_scene(folder)
    path = folder / "experiment.yaml"
    path.write_text(yaml.safe_dump(data or SMALL_EXPERIMENT, sort_keys=False))
    return path


def run_in(run_dir, experiment_file, method="cmaes", budget=12, seed=3, workers=1, on_finish=None):
    """The candidates of a run of `experiment_file` into `run_dir` (resumed if it holds one)."""
    experiment, scene = load_experiment(experiment_file)
    return run_to_end(experiment, scene, run_dir, RunSettings(method, budget, seed, workers), on_finish)


def outcome(candidates):
    """What two runs that should be the same must agree on (timing aside)."""
    return [(c.id, c.generation, c.values, c.status, c.volumes) for c in candidates]


def optimised_run(experiment_file, run_dir, *flags) -> Path:
    """`run_dir` after `mss-layout optimise experiment_file --out run_dir *flags` exited 0."""
    assert main(["optimise", str(experiment_file), "--out", str(run_dir), *flags]) == 0
    return run_dir


class Interrupt(Exception):
    """What `stop_after` raises inside a run, as a crash would end it."""


def stop_after(count: int):
    """A run's `on_finish` callback that raises `Interrupt` when the `count`-th candidate finishes."""
    finished = []

    def on_finish(candidate, best):
        finished.append(candidate.id)
        if len(finished) == count:
            raise Interrupt

    return on_finish


@pytest.fixture
def experiment_file(tmp_path) -> Path:
    return write_experiment(tmp_path)
