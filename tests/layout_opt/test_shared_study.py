"""Several drivers sharing one study through Optuna's RDB storage (SQLite here)."""

import os
import subprocess
import sys

from layout_opt.experiment import load_experiment
from layout_opt.run import RunSettings, run_to_end
from tests.layout_opt.conftest import outcome


def test_two_drivers_on_one_storage_give_the_single_driver_candidates(tmp_path, experiment_file):
    experiment, scene = load_experiment(experiment_file)
    alone = run_to_end(experiment, scene, tmp_path / "alone", RunSettings("cmaes", 12, 3, 1))
    storage = f"sqlite:///{tmp_path / 'shared.db'}"
    drivers = [
        subprocess.Popen(
            [sys.executable, "-m", "layout_opt.cli", "optimise", str(experiment_file), "--out", str(tmp_path / f"driver{k}"),
             "--budget", "12", "--storage", storage, "--no-record"],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=os.environ | {"PYTHONPATH": os.getcwd()},
        )
        for k in (1, 2)
    ]
    for driver in drivers:
        assert driver.wait(timeout=300) == 0, driver.stderr.read().decode()
    shared = run_to_end(experiment, scene, tmp_path / "reader", RunSettings("cmaes", 12, 3, 1), storage=storage)
    assert outcome(shared) == outcome(alone)
    rows = [(tmp_path / f"driver{k}" / "candidates.csv").read_text().splitlines() for k in (1, 2)]
    assert [r.split(",")[:2] for r in rows[0]] == [r.split(",")[:2] for r in rows[1]]
    assert (tmp_path / "driver1" / "best" / "scene.yaml").read_bytes() == (tmp_path / "driver2" / "best" / "scene.yaml").read_bytes()
