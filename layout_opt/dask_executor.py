"""Candidates evaluated on a Dask cluster (`--executor dask --scheduler ADDRESS|local`).

The design space, the experiment and the bytes of every mesh the scene uses reach each worker
once, in a worker plugin (a worker that joins later, or restarts, gets them too); a task is then
only (id, design vector). Dask reschedules the task of a worker that dies mid-candidate on
another one, and `retries` re-runs a task that raised. Results come back as they complete; the
run loop journals each once, by id, so where or in which order a candidate ran changes nothing.
"""

import dataclasses
import hashlib
import logging
import uuid
from concurrent.futures import CancelledError
from contextlib import suppress
from pathlib import Path

from distributed import Client, LocalCluster, WorkerPlugin, as_completed, get_worker
from distributed.comm.core import CommClosedError

from mss import Evaluator

from .errors import SchedulerError, WorkersLost
from .executors import assess_candidate

PLUGIN_NAME = "mss-layout-run"
TASK_RETRIES = 2
LOST_CLOSE_S = 2  # s to wait for a lost scheduler when closing


class RunContextPlugin(WorkerPlugin):
    """Gives each worker the run's design space and experiment, with the meshes as local files."""

    def __init__(self, space, experiment):
        self.space, self.experiment = space, experiment
        self.meshes = {str(o.mesh): Path(o.mesh).read_bytes() for o in space.scene.obstacles if o.mesh is not None}
        self.context = None

    def setup(self, worker):
        folder = Path(worker.local_directory) / "mss-layout-meshes"
        folder.mkdir(parents=True, exist_ok=True)
        local = {}
        for original, content in self.meshes.items():
            path = folder / (hashlib.sha256(content).hexdigest()[:16] + Path(original).suffix)
            if not path.exists():
                path.write_bytes(content)
            local[original] = path
        obstacles = [o.model_copy(update={"mesh": local[str(o.mesh)]}) if o.mesh is not None else o for o in self.space.scene.obstacles]
        scene = self.space.scene.model_copy(update={"obstacles": obstacles})
        self.context = (dataclasses.replace(self.space, scene=scene), self.experiment, Evaluator())


def _assess_on_worker(candidate_id: int, values):
    context = get_worker().plugins[PLUGIN_NAME].context
    return assess_candidate(*context, candidate_id, values)


class DaskExecutor:
    """A Dask client: on a `LocalCluster` of `workers` processes on 127.0.0.1, or on `scheduler`."""

    def __init__(self, space, experiment, workers: int, scheduler: str):
        self.cluster, self.address, self.lost = None, scheduler, False
        self._log_levels = _quiet_distributed()
        try:
            if scheduler == "local":
                self.cluster = LocalCluster(
                    n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                    dashboard_address=None, silence_logs=logging.ERROR,
                )
                self.client = Client(self.cluster)
            else:
                self.client = Client(scheduler, timeout="5s")
        except (OSError, TimeoutError, ValueError, TypeError) as error:
            raise SchedulerError(f"--scheduler: cannot reach the Dask scheduler '{scheduler}' ({error}); start one with 'dask scheduler'") from None
        self.client.register_plugin(RunContextPlugin(space, experiment), name=PLUGIN_NAME)
        self.token = uuid.uuid4().hex[:8]

    def run(self, tasks):
        futures = [
            self.client.submit(_assess_on_worker, candidate_id, values, key=f"mss-candidate-{self.token}-{candidate_id}", retries=TASK_RETRIES, pure=False)
            for candidate_id, values in tasks
        ]
        try:
            for future in as_completed(futures):
                yield future.result()
        except (CancelledError, CommClosedError, OSError, TimeoutError) as error:
            self.lost = True
            raise WorkersLost(
                f"lost the Dask scheduler '{self.address}' ({type(error).__name__}); the journal keeps every finished "
                "candidate: restart the scheduler and resume with --resume"
            ) from None

    def close(self):
        try:
            if self.lost:  # nothing to say goodbye to: do not wait for the scheduler's reconnect timeouts
                with suppress(TimeoutError, OSError, CommClosedError, CancelledError):
                    self.client.close(timeout=LOST_CLOSE_S)
                    if self.cluster is not None:
                        self.cluster.close(timeout=LOST_CLOSE_S)
                return
            self.client.close()
            if self.cluster is not None:
                self.cluster.close()
        finally:
            for name, level in self._log_levels.items():
                logging.getLogger(name).setLevel(level)


def _quiet_distributed() -> dict[str, int]:
    """Silence Dask's own loggers (a lost scheduler makes them print tracebacks while the client
    retries); the run reports in one line itself. Returns the levels to restore."""
    names = ["distributed", *(n for n in logging.root.manager.loggerDict if n.startswith("distributed."))]
    levels = {name: logging.getLogger(name).level for name in names}
    for name in names:
        logging.getLogger(name).setLevel(logging.CRITICAL)
    return levels
