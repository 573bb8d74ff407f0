"""Atomic output: a staged folder swaps in whole, and the partial folders of killed writers go."""

import os
import subprocess
import sys

import pytest

from mss.files import process_alive, remove_dead_partials, staged_folder


def _dead_pid() -> int:
    process = subprocess.Popen([sys.executable, "-c", "pass"])
    process.wait()
    return process.pid


def test_the_partials_of_dead_writers_are_removed_and_no_others(tmp_path):
    dead, live = _dead_pid(), os.getppid()
    assert not process_alive(dead) and process_alive(live)
    (tmp_path / f".out.partial-{dead}").mkdir()
    (tmp_path / f".out.partial-{dead}" / "summary.json").write_text("{}")
    (tmp_path / f".out.partial-{live}").mkdir()
    (tmp_path / ".out.partial-notes").mkdir()
    (tmp_path / f".other.partial-{dead}").mkdir()
    (tmp_path / f".out.rrd.partial-{dead}").write_bytes(b"half a recording")
    with staged_folder(tmp_path / "out") as staging:
        (staging / "summary.json").write_text("{}")
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == sorted(["out", f".out.partial-{live}", ".out.partial-notes", f".other.partial-{dead}", f".out.rrd.partial-{dead}"])
    remove_dead_partials(tmp_path / "out.rrd")
    assert not (tmp_path / f".out.rrd.partial-{dead}").exists()


@pytest.mark.parametrize("pid", [2**40, 2**70])
def test_a_pid_no_process_can_have_is_not_alive(pid):
    assert not process_alive(pid)
