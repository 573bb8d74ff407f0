"""Where candidates are evaluated: in this process, in a local pool of worker processes, or on a
Dask cluster (`dask_executor`).

Each worker receives the design space and the experiment once (at start-up), keeps its own
`Evaluator` cache, and turns (id, design vector) into (id, Assessment). Results come back as
they finish; the run loop journals them in any order, ids being fixed beforehand. A pool worker
that dies takes its pool with it: a new pool re-runs the candidates that had not come back. A
worker whose driver is gone (killed) exits instead of lingering.
"""

import os
import signal
import threading
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

from mss import Evaluator

from .errors import WorkersLost
from .objective import assess
from .run_settings import EXECUTORS

_worker_context = None  # (space, experiment, evaluator) of this worker process
POOL_RESTARTS = 3  # new pools after a worker died, per batch of candidates, before giving up
ORPHAN_CHECK_S = 1.0  # s between a worker's looks at whether its driver still lives


def _start_worker(space, experiment, driver: int) -> None:
    """Worker start-up: Ctrl-C is the driver's to handle (it stops the pool and says how to resume);
    a worker exits when its driver is gone."""
    global _worker_context
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _worker_context = (space, experiment, Evaluator())
    threading.Thread(target=_exit_when_orphaned, args=(driver,), daemon=True).start()


def _exit_when_orphaned(driver: int) -> None:
    while os.getppid() == driver:
        threading.Event().wait(ORPHAN_CHECK_S)
    os._exit(1)


def assess_candidate(space, experiment, evaluator, candidate_id: int, values):
    """(id, Assessment) of candidate `candidate_id`; candidate 0 is the unchanged scene."""
    return candidate_id, assess(space.layout(values, baseline=candidate_id == 0), experiment, evaluator)


def _assess(candidate_id: int, values):
    return assess_candidate(*_worker_context, candidate_id, values)


class InlineExecutor:
    """Evaluates in the calling process, one candidate after the other."""

    def __init__(self, space, experiment):
        self.space, self.experiment, self.evaluator = space, experiment, Evaluator()

    def run(self, tasks):
        for candidate_id, values in tasks:
            yield assess_candidate(self.space, self.experiment, self.evaluator, candidate_id, values)

    def close(self):
        pass


class PoolExecutor:
    """A local pool of `workers` processes, replaced (and its unfinished candidates re-run) when
    one of them dies."""

    def __init__(self, space, experiment, workers: int):
        self._start = lambda: ProcessPoolExecutor(max_workers=workers, initializer=_start_worker, initargs=(space, experiment, os.getpid()))
        self.pool = self._start()

    def run(self, tasks):
        owed = dict(tasks)
        for _ in range(POOL_RESTARTS + 1):
            try:
                futures = {self.pool.submit(_assess, candidate_id, values): candidate_id for candidate_id, values in owed.items()}
                pending = set(futures)
                while pending:
                    done, pending = wait(pending, return_when=FIRST_COMPLETED)
                    for future in done:
                        result = future.result()
                        del owed[futures[future]]
                        yield result
                return
            except BrokenProcessPool:
                self.pool.shutdown(wait=True, cancel_futures=True)
                self.pool = self._start()
        raise WorkersLost(
            f"worker processes kept dying ({POOL_RESTARTS + 1} pools in a row; out of memory?); the journal keeps every "
            "finished candidate: resume with --resume, perhaps with fewer --workers"
        )

    def close(self):
        self.pool.shutdown(wait=True, cancel_futures=True)




def make_executor(space, experiment, workers: int, executor: str = "local", scheduler: str | None = None):
    """`local`: this process (1 worker) or a process pool; `dask`: a Dask cluster at `scheduler`."""
    if executor == "dask":
        from .dask_executor import DaskExecutor

        return DaskExecutor(space, experiment, workers, scheduler or "local")
    if executor != "local":
        raise ValueError(f"unknown executor '{executor}'; choose one of: {', '.join(EXECUTORS)}")
    return InlineExecutor(space, experiment) if workers <= 1 else PoolExecutor(space, experiment, workers)
