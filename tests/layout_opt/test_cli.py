"""CLI conventions: --version, --json on evaluate and optimise, progress lines in a log, no wrapping."""

import json
import os
import subprocess
import sys

import optuna
import pytest

import layout_opt
from layout_opt.cli import main
from layout_opt.progress import Counter, duration_words
from rich.console import Console
from tests.layout_opt.conftest import write_experiment


def test_version(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0
    assert capsys.readouterr().out == f"mss-layout {layout_opt.__version__}\n"


def test_evaluate_json_is_one_object_on_stdout_and_lines_are_not_wrapped(tmp_path, scene_file, capsys):
    out = tmp_path / ("a-folder-with-a-long-name-" * 4) / "out"
    assert main(["evaluate", str(scene_file), "--out", str(out), "--json", "--maps", "grid"]) == 0
    captured = capsys.readouterr()
    result = json.loads(captured.out)  # one object, nothing else on stdout
    written = json.loads((out / "summary.json").read_text())
    assert result["command"] == "evaluate" and result["exit_status"] == 0 and result["out"] == str(out)
    assert result["summary"]["volume_m3"] == written["volume_m3"] and "summary.json" in result["files"]
    assert f"wrote {out}/" in captured.err.splitlines()  # a path past 80 columns stays on its line
    assert "volume [m^3]" in captured.err


class Clock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


def test_counter_prints_a_plain_line_every_interval_with_rate_and_time_left():
    console = Console(record=True, width=60, file=open(os.devnull, "w"), force_terminal=False)
    clock = Clock()
    with Counter(console, "optimise", 40, "candidates", done=10, interval_s=5.0, clock=clock) as counter:
        for step in range(1, 21):  # one candidate per second
            clock.now += 1.0
            counter.update(10 + step, f"best {step}.000 m^3 (#{step})")
    lines = console.export_text().splitlines()
    assert lines[0] == "optimise: 10/40 candidates (25%), 0.00 candidates/s, time left unknown, 0 s elapsed"
    assert lines[1] == "optimise: 15/40 candidates (38%), 1.00 candidates/s, about 25 s left, 5 s elapsed; best 5.000 m^3 (#5)"
    assert len(lines) == 5 and lines[-1].startswith("optimise: 30/40 candidates (75%), 1.00 candidates/s, about 10 s left, 20 s elapsed")


def test_duration_words():
    assert [duration_words(s) for s in (4.4, 59.6, 200, 3725)] == ["4 s", "1 min 00 s", "3 min 20 s", "1 h 02 min"]


def test_optimise_json_and_its_log(tmp_path):
    """As from a log file: progress lines while it runs, one JSON object on stdout at the end."""
    experiment = write_experiment(tmp_path)
    with open(tmp_path / "log.txt", "w") as log:
        done = subprocess.run(
            [sys.executable, "-m", "layout_opt.cli", "optimise", str(experiment), "--out", str(tmp_path / "run"), "--no-record", "--budget", "4", "--json"],
            stdout=subprocess.PIPE, stderr=log, text=True, env={**os.environ, "PYTHONPATH": os.getcwd()}, timeout=300,
        )
    assert done.returncode == 0
    result = json.loads(done.stdout)
    best = result["best"]
    assert result["evaluated"] == 4 and best["volume_m3"]["feasible_m3"] >= best["baseline_volume_m3"]
    study = optuna.load_study(study_name="mss-layout", storage=f"sqlite:///{tmp_path / 'run' / 'study.db'}")
    assert study.metric_names == ["feasible_m3"]  # the objective's name in optuna-dashboard
    log = (tmp_path / "log.txt").read_text().splitlines()
    assert log[0].startswith("optimise: 0/4 candidates (0%)")
    assert log[-2].startswith("optimise: 4/4 candidates (100%)") and ", done, " in log[-2]
    assert log[-1].startswith(f"best: candidate {best['candidate']}, feasible")
