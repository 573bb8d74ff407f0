"""Interrupts and dying processes (issue 18): Ctrl-C at any moment ends in one line with exit 130
and the resume hint; a killed driver leaves no pool workers; a killed pool worker's candidates
re-run; a lost Dask scheduler ends in one line. The rest of the run is as if nothing happened."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil

from layout_opt.cli import main
from layout_opt.executors import PoolExecutor
from layout_opt.experiment import load_experiment
from layout_opt.journal import Journal
from layout_opt.run import Run, RunSettings
from layout_opt.run_dir import journal_url
from tests.layout_opt.conftest import outcome, run_in, write_experiment
from tests.layout_opt.test_kill import _optimise

ENV = os.environ | {"PYTHONPATH": os.getcwd()}


def _mapped(pid: int, library: str) -> bool:
    try:
        return library in Path(f"/proc/{pid}/maps").read_text()
    except OSError:  # the process is gone
        return True


def test_ctrl_c_during_the_imports_exits_130_without_a_traceback(tmp_path):
    """Sent once numpy's library is loaded, so the heavy imports are under way however loaded the
    machine is (a fixed delay sent it, under load, while Python itself was still starting: its own
    startup, before any of this program runs, ends on Ctrl-C with signal 2 instead)."""
    experiment = write_experiment(tmp_path)
    command = [sys.executable, "-m", "layout_opt.cli", "optimise", str(experiment), "--out", str(tmp_path / "run")]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=ENV, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    while not _mapped(process.pid, "_multiarray_umath"):
        time.sleep(0.005)
    process.send_signal(signal.SIGINT)
    assert process.wait(timeout=60) == 130
    stderr = process.stderr.read().decode()
    assert "Traceback" not in stderr and stderr.count("\n") == 1 and "interrupted" in stderr
    assert not (tmp_path / "run").exists()


def test_ctrl_c_inside_a_journal_read_exits_130_with_the_hint_and_resumes(tmp_path, capsys, monkeypatch):
    experiment = write_experiment(tmp_path)
    read = Journal.candidates
    calls = {"n": 0}

    def interrupted_read(self):
        calls["n"] += 1
        if calls["n"] == 4:
            raise KeyboardInterrupt  # as Ctrl-C lands inside a query
        return read(self)

    monkeypatch.setattr(Journal, "candidates", interrupted_read)
    run_dir = tmp_path / "run"
    assert main(["optimise", str(experiment), "--out", str(run_dir), "--budget", "4", "--no-record"]) == 130
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.count("\n") == 1 and "journal is intact. Resume with:" in err and "--resume" in err
    monkeypatch.setattr(Journal, "candidates", read)
    assert main(["optimise", str(experiment), "--out", str(run_dir), "--resume", "--no-record"]) == 0
    experiment_model, scene = load_experiment(experiment)
    candidates = Run(experiment_model, scene, RunSettings("cmaes", 4, 3, 1)).open_journal(journal_url(run_dir)).candidates()
    assert sum(c.evaluated for c in candidates) == 4 and all(c.finished for c in candidates)


def test_a_killed_driver_leaves_no_pool_workers(tmp_path):
    experiment = write_experiment(tmp_path)
    run_dir = tmp_path / "run"
    process = _optimise(experiment, run_dir, "--workers", "2", "--budget", "60")
    driver = psutil.Process(process.pid)
    while process.poll() is None and len(driver.children(recursive=True)) < 2:
        time.sleep(0.02)
    workers = driver.children(recursive=True)
    assert len(workers) == 2, "the pool did not start"
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=30)
    gone, alive = psutil.wait_procs(workers, timeout=20)
    assert not alive, f"orphaned workers: {[p.pid for p in alive]}"


def test_a_killed_pool_worker_costs_nothing(tmp_path):
    experiment_file = write_experiment(tmp_path)
    reference = run_in(tmp_path / "reference", experiment_file, budget=5)
    experiment, scene = load_experiment(experiment_file)
    run = Run(experiment, scene, RunSettings("cmaes", 5, 3, 2))
    (tmp_path / "run").mkdir()
    run.open_journal(journal_url(tmp_path / "run"))
    executor = PoolExecutor(run.space, experiment, 2)
    killed = []

    def kill_a_worker(candidate, best):
        if not killed and candidate.id >= 1:
            victim = next(iter(executor.pool._processes.values()))
            os.kill(victim.pid, signal.SIGKILL)
            killed.append(victim.pid)

    run.on_finish = kill_a_worker
    assert outcome(run.execute(executor)) == outcome(reference)
    assert killed
