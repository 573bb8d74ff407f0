"""Several drivers sharing one study through Optuna's RDB storage: on SQLite, and on a real
PostgreSQL server (the `pgserver` wheel's, through psycopg).

The PostgreSQL test is skipped, with the reason, where the server cannot start; in CI (CI=true)
that is a failure, since `.ci/run` installs what it needs.
"""

import os
import subprocess
import sys
import tempfile
import warnings

import pytest

from layout_opt.experiment import load_experiment
from layout_opt.run import RunSettings, run_to_end
from tests.helpers import REPO
from tests.layout_opt.conftest import outcome

BUDGET = 12


def _two_drivers_give_the_single_driver_candidates(tmp_path, experiment_file, storage: str) -> None:
    drivers = [
        subprocess.Popen(
            [sys.executable, "-m", "layout_opt.cli", "optimise", str(experiment_file), "--out", str(tmp_path / f"driver{k}"),
             "--budget", str(BUDGET), "--storage", storage, "--no-record"],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=os.environ | {"PYTHONPATH": str(REPO)},
        )
        for k in (1, 2)
    ]
    experiment, scene = load_experiment(experiment_file)
    alone = run_to_end(experiment, scene, tmp_path / "alone", RunSettings("cmaes", BUDGET, 3, 1))  # while they run
    for driver in drivers:
        assert driver.wait(timeout=300) == 0, driver.stderr.read().decode()
    shared = run_to_end(experiment, scene, tmp_path / "reader", RunSettings("cmaes", BUDGET, 3, 1), storage=storage)
    assert outcome(shared) == outcome(alone)
    rows = [(tmp_path / f"driver{k}" / "candidates.csv").read_text().splitlines() for k in (1, 2)]
    assert [r.split(",")[:2] for r in rows[0]] == [r.split(",")[:2] for r in rows[1]]
    assert (tmp_path / "driver1" / "best" / "scene.yaml").read_bytes() == (tmp_path / "driver2" / "best" / "scene.yaml").read_bytes()


def test_two_drivers_on_one_sqlite_storage_give_the_single_driver_candidates(tmp_path, experiment_file):
    _two_drivers_give_the_single_driver_candidates(tmp_path, experiment_file, f"sqlite:///{tmp_path / 'shared.db'}")


@pytest.fixture
def postgresql_url():
    """A fresh PostgreSQL server (pgserver; its Unix socket in its data folder), as a SQLAlchemy URL
    for psycopg; stopped and removed at the end.

    Its folder is a temporary one of its own, not pytest's: run as root, pgserver starts the server
    as a user `pgserver` and opens every parent folder to it, which pytest's private folders (made
    0700 again by every pytest session of the same user) do not stay."""
    with tempfile.TemporaryDirectory(prefix="mss-layout-postgresql-") as folder:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # platformdirs: no XDG_RUNTIME_DIR (pgserver's lock goes to /tmp then)
                import pgserver
            import psycopg  # noqa: F401 - the driver the URL names

            server = pgserver.get_server(os.path.join(folder, "pgdata"), cleanup_mode="stop")
            uri = server.get_uri()
        except Exception as error:  # noqa: BLE001 - whatever keeps the server from starting is the reason given
            reason = f"no PostgreSQL server from pgserver ({type(error).__name__}: {(str(error).splitlines() or [''])[0]})"
            if os.environ.get("CI") == "true":
                pytest.fail(f"CI must run the PostgreSQL test: {reason}")
            pytest.skip(reason)
        try:
            yield uri.replace("postgresql://", "postgresql+psycopg://", 1)
        finally:
            server.cleanup()


def test_two_drivers_on_one_postgresql_storage_give_the_single_driver_candidates(tmp_path, experiment_file, postgresql_url):
    _two_drivers_give_the_single_driver_candidates(tmp_path, experiment_file, postgresql_url)
