"""Candidates on a Dask LocalCluster (two worker processes on 127.0.0.1): same results, survives a killed worker."""

import os
import signal

from hypothesis import given
from hypothesis import strategies as st

from layout_opt.dask_executor import TASKS_PER_THREAD, DaskExecutor, RunContextPlugin, batches
from layout_opt.design_space import DesignSpace
from layout_opt.experiment import load_experiment
from layout_opt.run import RunSettings, best_candidate, run_to_end
from tests.layout_opt.conftest import outcome


def test_dask_local_cluster_gives_the_local_pools_candidates(tmp_path, experiment_file):
    experiment, scene = load_experiment(experiment_file)
    pool = run_to_end(experiment, scene, tmp_path / "pool", RunSettings("cmaes", 10, 3, 2))
    dask = run_to_end(experiment, scene, tmp_path / "dask", RunSettings("cmaes", 10, 3, 2, "dask", "local"))
    assert outcome(dask) == outcome(pool)
    assert best_candidate(dask).id == best_candidate(pool).id


@given(st.integers(0, 500), st.integers(0, 64))
def test_batches_keep_every_candidate_once_in_order_and_every_thread_busy(count, threads):
    tasks = [(i, [float(i)]) for i in range(count)]
    cut = batches(tasks, threads)
    slots = max(threads, 1)
    assert [t for batch in cut for t in batch] == tasks
    sizes = [len(b) for b in cut]
    assert all(size == sizes[0] for size in sizes[:-1]) and all(0 < size <= sizes[0] for size in sizes)  # equal, the last one smaller
    assert min(count, slots) <= len(cut) <= TASKS_PER_THREAD * slots  # a batch for every thread, a few round trips
    if count <= TASKS_PER_THREAD * slots:
        assert all(len(b) == 1 for b in cut)


def test_a_worker_reads_no_mesh_file_and_shares_each_mesh_body_across_its_candidates(tmp_path, experiment_file):
    """The plugin as a worker receives it (pickled): its layouts keep the body that travelled, so
    the mesh's structures are built once per worker, not once per candidate."""
    import pickle
    import shutil

    experiment, scene = load_experiment(experiment_file)
    plugin = pickle.loads(pickle.dumps(RunContextPlugin(DesignSpace.from_experiment(experiment, scene), experiment)))
    shutil.rmtree(tmp_path / "meshes")  # a worker elsewhere has no copy of the files
    plugin.setup(worker=None)
    space = plugin.context[0]
    bodies = [space.layout(values).obstacle("block").mesh_body for values in ([1.5, 2.0], [4.0, 3.5])]
    assert bodies[0] is bodies[1] is space.scene.obstacle("block").mesh_body


class KillingExecutor(DaskExecutor):
    """Kills one worker process after the first result of the first batch with work left."""

    killed = False

    def run(self, tasks):
        tasks = list(tasks)
        for index, result in enumerate(super().run(tasks)):
            if not self.killed and index == 0 and len(tasks) > 2:
                pids = self.client.run(os.getpid)
                os.kill(next(iter(pids.values())), signal.SIGKILL)
                KillingExecutor.killed = True
            yield result


def test_a_worker_killed_mid_run_loses_nothing(tmp_path, experiment_file, monkeypatch):
    experiment, scene = load_experiment(experiment_file)
    import layout_opt.dask_executor as module

    monkeypatch.setattr(module, "DaskExecutor", KillingExecutor)
    reference = run_to_end(experiment, scene, tmp_path / "pool", RunSettings("cmaes", 10, 3, 1))
    survived = run_to_end(experiment, scene, tmp_path / "dask", RunSettings("cmaes", 10, 3, 2, "dask", "local"))
    assert KillingExecutor.killed
    assert outcome(survived) == outcome(reference)
    ids = [c.id for c in survived]
    assert ids == sorted(set(ids))  # every candidate exactly once


def test_an_unreachable_scheduler_is_refused(tmp_path, experiment_file, capsys):
    from layout_opt.cli import main

    assert main(["optimise", str(experiment_file), "--out", str(tmp_path / "r"), "--executor", "dask", "--scheduler", "tcp://127.0.0.1:1"]) == 2
    err = capsys.readouterr().err
    assert "cannot reach the Dask scheduler" in err and err.count("\n") == 1
    assert not (tmp_path / "r").exists()  # the refusal came after RUN_DIR was made: it is gone again



def test_a_lost_scheduler_ends_in_one_line_and_keeps_the_journal(tmp_path, experiment_file, capsys, monkeypatch):
    """A scheduler of its own (no workers, so the candidates wait), SIGKILLed once they are submitted."""
    import socket
    import subprocess
    import sys
    import threading
    import time

    import layout_opt.dask_executor as module
    from layout_opt.cli import main

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    scheduler = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        while True:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
                break
            except OSError:
                assert scheduler.poll() is None, "the scheduler did not start"
                time.sleep(0.1)

        class HeadNodeCrash(DaskExecutor):
            def run(self, tasks):
                threading.Timer(0.5, scheduler.kill).start()
                yield from super().run(tasks)

        monkeypatch.setattr(module, "DaskExecutor", HeadNodeCrash)
        run_dir = tmp_path / "run"
        address = f"tcp://127.0.0.1:{port}"
        code = main(["optimise", str(experiment_file), "--out", str(run_dir), "--executor", "dask", "--scheduler", address, "--no-record"])
    finally:
        scheduler.kill()
        scheduler.wait()
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err and err.count("\n") == 1, err
    assert f"lost the Dask scheduler '{address}'" in err and "resume with --resume" in err
    assert (run_dir / "study.db").is_file() and (run_dir / "run.json").is_file()  # resumable
