"""A Dask cluster started by hand, as the README says: the real `dask scheduler` and `dask worker`
command lines as processes on 127.0.0.1 (not a LocalCluster), and `optimise --scheduler tcp://...`.
One worker is SIGKILLed while it evaluates; the run must end with the candidates of an
uninterrupted local run.
"""

import os
import signal
import socket
import subprocess
import sys
import time

import pytest

import layout_opt.dask_executor as dask_executor
from layout_opt.cli import main
from tests.helpers import REPO
from tests.layout_opt.test_kill import _rows

START_S = 120  # s for the processes to come up on a loaded machine


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@pytest.fixture
def cluster(tmp_path):
    """(scheduler address, the two `dask worker` processes, a function that waits until both have
    joined): one thread each and no nanny, so a killed worker stays dead and the other one must
    finish its work. The processes start while the test goes on."""
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = os.environ | {"PYTHONPATH": str(REPO)}  # the workers unpickle the run's plugin: they import layout_opt
    logs = tmp_path / "logs"
    logs.mkdir()

    def start(name: str, *argv: str) -> subprocess.Popen:
        with (logs / f"{name}.log").open("wb") as log:
            return subprocess.Popen([sys.executable, "-m", "dask", *argv], stdout=log, stderr=subprocess.STDOUT, env=env)

    def joined():
        from distributed import Client

        deadline = time.monotonic() + START_S
        with Client(address, timeout=f"{START_S}s") as client:
            while len(client.scheduler_info()["workers"]) < 2:
                assert all(p.poll() is None for p in processes), "a dask process exited: " + " | ".join(
                    f.read_text()[-300:] for f in sorted(logs.iterdir()))
                assert time.monotonic() < deadline, "the dask workers did not join the scheduler"
                time.sleep(0.2)

    processes = [start("scheduler", "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard")]
    try:
        processes += [
            start(f"worker{k}", "worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard",
                  "--name", f"worker{k}", "--local-directory", str(tmp_path / f"worker{k}"))
            for k in (1, 2)
        ]
        yield address, processes[1:], joined
    finally:
        for process in processes:
            process.kill()
            process.wait()


class KillsABusyWorker(dask_executor.DaskExecutor):
    """SIGKILLs the worker that is evaluating a batch when the first result of a generation with
    batches left comes back; `killed` is its pid."""

    killed = None

    def run(self, tasks):
        tasks = list(tasks)
        for result in super().run(tasks):
            if KillsABusyWorker.killed is None and len(tasks) > 2:
                busy = [address for address, keys in self.client.processing().items() if keys]
                if busy:
                    pid = self.client.run(os.getpid, workers=busy[:1])[busy[0]]
                    os.kill(pid, signal.SIGKILL)
                    KillsABusyWorker.killed = pid
            yield result


def test_a_worker_killed_mid_run_on_a_hand_started_cluster_loses_nothing(tmp_path, experiment_file, cluster, monkeypatch):
    address, workers, joined = cluster
    flags = ["--budget", "10", "--seed", "3", "--no-record"]
    assert main(["optimise", str(experiment_file), "--out", str(tmp_path / "local"), *flags]) == 0
    joined()
    monkeypatch.setattr(dask_executor, "DaskExecutor", KillsABusyWorker)
    assert main(["optimise", str(experiment_file), "--out", str(tmp_path / "dask"), *flags, "--executor", "dask", "--scheduler", address]) == 0
    assert KillsABusyWorker.killed in [w.pid for w in workers]
    assert [w.poll() for w in workers].count(-signal.SIGKILL) == 1  # one worker died; the other did the rest
    assert _rows(tmp_path / "dask") == _rows(tmp_path / "local")  # every candidate, once, as the local run has it
