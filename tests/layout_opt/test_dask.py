"""Candidates on a Dask LocalCluster (two worker processes on 127.0.0.1): same results, survives a killed worker."""

import os
import signal


from layout_opt.dask_executor import DaskExecutor
from layout_opt.experiment import load_experiment
from layout_opt.run import Run, RunSettings, best_candidate, run_to_end
from tests.layout_opt.test_run import outcome


def test_dask_local_cluster_gives_the_local_pools_candidates(tmp_path, experiment_file):
    experiment, scene = load_experiment(experiment_file)
    pool = run_to_end(experiment, scene, tmp_path / "pool", RunSettings("cmaes", 10, 3, 2))
    dask = run_to_end(experiment, scene, tmp_path / "dask", RunSettings("cmaes", 10, 3, 2, "dask", "local"))
    assert outcome(dask) == outcome(pool)
    assert best_candidate(dask).id == best_candidate(pool).id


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


class SchedulerLosingExecutor(DaskExecutor):
    """Stops the LocalCluster's scheduler after the first result, as a crashed head node would."""

    def run(self, tasks):
        for result in super().run(tasks):
            yield result
            self.cluster.sync(self.cluster.scheduler.close)


def test_a_lost_scheduler_ends_in_one_line_and_keeps_the_journal(tmp_path, experiment_file, capsys, monkeypatch):
    from layout_opt.cli import main
    import layout_opt.dask_executor as module

    monkeypatch.setattr(module, "DaskExecutor", SchedulerLosingExecutor)
    run_dir = tmp_path / "run"
    code = main(["optimise", str(experiment_file), "--out", str(run_dir), "--executor", "dask", "--scheduler", "local", "--budget", "6", "--no-record"])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err, err
    assert [line for line in err.splitlines() if "error" in line] == [err.strip().splitlines()[-1]]
    assert "lost the Dask scheduler 'local'" in err and "resume with --resume" in err
    experiment, scene = load_experiment(experiment_file)
    finished = [c for c in Run(experiment, scene, RunSettings("cmaes", 6, 3, 1, "dask", "local")).open_journal(run_dir).candidates() if c.finished]
    assert [c.id for c in finished] == [0]  # the baseline came back before the loss, and is kept
