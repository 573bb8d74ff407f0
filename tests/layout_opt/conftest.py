"""Fixtures for the search: a small experiment over the coarse test scene."""

from pathlib import Path

import pytest
import yaml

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


@pytest.fixture
def experiment_file(tmp_path) -> Path:
    return write_experiment(tmp_path)
