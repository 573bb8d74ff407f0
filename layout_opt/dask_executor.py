"""Candidates evaluated on a Dask cluster (`--executor dask --scheduler ADDRESS|local`).

The design space, the experiment and every mesh the scene uses (loaded: `RunContextPlugin`)
reach each worker once, in a worker plugin (a worker that joins later, or restarts, gets them
too), and the plugin keeps the worker's `Evaluator` across tasks. A task is a batch of (id,
design vector) pairs: a generation is cut into at least one and at most `TASKS_PER_THREAD`
batches per worker thread (`batches`), so every worker stays busy while a slow candidate runs
and a large generation costs a few round trips, not one per candidate. Dask reschedules the
tasks of a worker that dies on another one, and `retries` re-runs a task that raised. Results
come back as their batches complete; the run loop journals each once, by id, so where, in which
batch or in which order a candidate ran changes nothing.

The workers of a `LocalCluster` are forked from this process on Linux: they start with the
evaluator stack already imported (spawned ones import it again, seconds each on a small machine);
see `LOCAL_CLUSTER_CONFIG`.
"""

import logging
import math
import sys
import uuid
from concurrent.futures import CancelledError
from contextlib import ExitStack, suppress

import dask
from distributed import Client, LocalCluster, WorkerPlugin, as_completed, get_worker
from distributed.comm.core import CommClosedError

from mss import Evaluator

from .errors import SchedulerError, WorkersLost
from .executors import assess_candidate

PLUGIN_NAME = "mss-layout-run"
TASK_RETRIES = 2
LOST_CLOSE_S = 2  # s to wait for a lost scheduler when closing
TASKS_PER_THREAD = 2  # batches per worker thread and generation (fewer when it has fewer candidates)
# A LocalCluster is this run's own: its workers are forked from this process on Linux (they start
# with the evaluator stack imported), and its housekeeping is slowed down to what a run needs (idle,
# a LocalCluster of two took 7% of a core with the defaults' wake-ups every 10-20 ms, 1.5% with these).
LOCAL_CLUSTER_CONFIG = {
    "distributed.worker.multiprocessing-method": "fork" if sys.platform.startswith("linux") else "spawn",
    "distributed.worker.profile.enabled": False,  # statistical profiles for a dashboard (there is none) every 10 ms
    "distributed.admin.tick.interval": "500ms",  # event-loop health check, 20 ms by default
    "distributed.admin.system-monitor.interval": "5s",  # 500 ms by default
    "distributed.worker.memory.monitor-interval": "1s",  # 100 ms by default
}


class RunContextPlugin(WorkerPlugin):
    """Gives each worker the run's design space and experiment, and keeps its `Evaluator`.

    The scene travels with its meshes loaded: each mesh obstacle carries its body (the mesh read
    and validated, shared by the obstacles of one file and by every layout made from them), so a
    worker needs no mesh files and builds each mesh's structures once (they do not pickle and are
    rebuilt there, `mss.meshes.MeshStructures`)."""

    def __init__(self, space, experiment):
        for obstacle in space.scene.obstacles:
            if obstacle.mesh is not None:
                obstacle.mesh_body  # noqa: B018 - loaded here (once per file) if it is not yet, so that it travels
        self.space, self.experiment = space, experiment
        self.context = None

    def setup(self, worker):
        self.context = (self.space, self.experiment, Evaluator())


def _assess_on_worker(batch):
    context = get_worker().plugins[PLUGIN_NAME].context
    return [assess_candidate(*context, candidate_id, values) for candidate_id, values in batch]


def batches(tasks: list, threads: int) -> list[list]:
    """`tasks` cut into consecutive batches of equal size (the last one smaller), about
    `TASKS_PER_THREAD` per worker thread: a worker that is done early takes another batch, and a
    thread's share is at most one batch more than another's."""
    size = max(1, math.ceil(len(tasks) / (TASKS_PER_THREAD * max(threads, 1))))
    return [tasks[start:start + size] for start in range(0, len(tasks), size)]


class DaskExecutor:
    """A Dask client: on a `LocalCluster` of `workers` processes on 127.0.0.1, or on `scheduler`."""

    def __init__(self, space, experiment, workers: int, scheduler: str):
        self.cluster, self.address, self.lost = None, scheduler, False
        self._restore = ExitStack()  # the loggers' levels and the start method, put back on close
        self._restore.callback(_restore_levels, _quiet_distributed())
        try:
            if scheduler == "local":
                # Restarted workers (after a crash) are started the same way, so the settings last until close
                self._restore.enter_context(dask.config.set(LOCAL_CLUSTER_CONFIG))
                self.cluster = LocalCluster(
                    n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                    dashboard_address=None, scheduler_kwargs={"dashboard_address": "127.0.0.1:0"}, silence_logs=logging.ERROR,
                )
                self.client = Client(self.cluster)
            else:
                self.client = Client(scheduler, timeout="5s")
        except (OSError, TimeoutError, ValueError, TypeError) as error:
            self._restore.close()
            raise SchedulerError(f"--scheduler: cannot reach the Dask scheduler '{scheduler}' ({error}); start one with 'dask scheduler'") from None
        self.client.register_plugin(RunContextPlugin(space, experiment), name=PLUGIN_NAME)
        self.token = uuid.uuid4().hex[:8]

    def run(self, tasks):
        try:
            threads = sum(self.client.nthreads().values())
            futures = [
                self.client.submit(_assess_on_worker, batch, key=f"mss-candidates-{self.token}-{batch[0][0]}", retries=TASK_RETRIES, pure=False)
                for batch in batches(list(tasks), threads)
            ]
            for future in as_completed(futures):
                yield from future.result()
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
            if self.cluster is None:  # a cluster started by hand keeps nothing of the run: its workers drop the context
                with suppress(OSError, TimeoutError, CommClosedError):  # best effort: the run's results are in already
                    self.client.unregister_worker_plugin(PLUGIN_NAME)
            self.client.close()
            if self.cluster is not None:
                self.cluster.close()
        finally:
            self._restore.close()


def _quiet_distributed() -> dict[str, int]:
    """Silence Dask's own loggers (a lost scheduler makes them print tracebacks while the client
    retries); the run reports in one line itself. Returns the levels to restore."""
    names = ["distributed", *(n for n in logging.root.manager.loggerDict if n.startswith("distributed."))]
    levels = {name: logging.getLogger(name).level for name in names}
    for name in names:
        logging.getLogger(name).setLevel(logging.CRITICAL)
    return levels


def _restore_levels(levels: dict[str, int]) -> None:
    for name, level in levels.items():
        logging.getLogger(name).setLevel(level)
