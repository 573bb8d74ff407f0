"""A run killed with SIGKILL at random moments, resumed each time, ends as an uninterrupted one."""

import csv
import os
import random
import signal
import sqlite3
import subprocess
import sys
import time

from tests.layout_opt.conftest import AUTO_EXPERIMENT, write_experiment

BUDGET = "20"  # room for two kills or more before the run ends (a lean loop gets far between two looks)


def _optimise(experiment, run_dir, *extra):
    command = [sys.executable, "-m", "layout_opt.cli", "optimise", str(experiment), "--out", str(run_dir), "--budget", BUDGET, *extra]
    return subprocess.Popen(
        command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=os.environ | {"PYTHONPATH": os.getcwd()},
        preexec_fn=_default_sigint,
    )


def _default_sigint():
    """Ctrl-C as a terminal gives it: a shell running us in the background may have ignored SIGINT."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _finished(run_dir) -> int:
    try:
        with sqlite3.connect(f"file:{run_dir / 'study.db'}?mode=ro", uri=True, timeout=5) as db:
            return db.execute("SELECT count(*) FROM trials WHERE state IN ('COMPLETE', 'FAIL')").fetchone()[0]
    except sqlite3.Error:
        return 0


def _rows(run_dir):
    with (run_dir / "candidates.csv").open() as file:
        return [{k: v for k, v in row.items() if k != "duration_s"} for row in csv.DictReader(file)]


def test_sigkill_at_random_moments_then_resume_loses_and_changes_nothing(tmp_path):
    experiment = write_experiment(tmp_path, AUTO_EXPERIMENT)  # the default search: every stage, rejections
    reference = tmp_path / "reference"
    assert _optimise(experiment, reference).wait(timeout=300) == 0
    run_dir = tmp_path / "killed"
    chooser = random.Random(1)
    kills = 0
    for attempt in range(4):
        process = _optimise(experiment, run_dir, "--resume")
        target = _finished(run_dir) + chooser.randint(1, 4)
        while process.poll() is None and _finished(run_dir) < target:
            time.sleep(0.01)
        time.sleep(chooser.uniform(0.0, 0.05))
        if process.poll() is None:
            process.send_signal(signal.SIGKILL)
            kills += 1
        process.wait(timeout=60)
    assert kills >= 2, "the run finished before it could be killed: raise the budget"
    finish = _optimise(experiment, run_dir, "--resume")
    assert finish.wait(timeout=300) == 0, finish.stderr.read().decode()
    assert _rows(run_dir) == _rows(reference)
    assert (run_dir / "best" / "scene.yaml").read_bytes() == (reference / "best" / "scene.yaml").read_bytes()


def test_ctrl_c_stops_cleanly_says_how_to_resume_and_loses_nothing(tmp_path):
    experiment = write_experiment(tmp_path)
    long_run = ("--budget", "60")  # long enough that the signal lands mid-run
    reference = tmp_path / "reference"
    assert _optimise(experiment, reference, *long_run).wait(timeout=300) == 0
    run_dir = tmp_path / "interrupted"
    process = _optimise(experiment, run_dir, "--workers", "2", *long_run)
    while process.poll() is None and _finished(run_dir) < 3:
        time.sleep(0.01)
    assert process.poll() is None, "the run ended before it could be interrupted"
    process.send_signal(signal.SIGINT)
    assert process.wait(timeout=120) == 130
    stderr = process.stderr.read().decode()
    assert "Traceback" not in stderr and "journal is intact" in stderr and "--resume" in stderr
    interrupted_at = _finished(run_dir)
    assert 3 <= interrupted_at < 60
    finish = subprocess.run(
        [sys.executable, "-m", "layout_opt.cli", "optimise", str(experiment), "--out", str(run_dir), *long_run, "--resume"],
        capture_output=True, text=True, env=os.environ | {"PYTHONPATH": os.getcwd()},
    )
    assert finish.returncode == 0, finish.stderr
    assert _rows(run_dir) == _rows(reference)
