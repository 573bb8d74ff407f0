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


def _version_files(folder) -> dict:
    return {p.name: p.read_text() for p in sorted(folder.iterdir())}


def test_an_existing_folder_is_replaced_whole_and_keeps_the_files_the_build_did_not_make(tmp_path):
    out = tmp_path / "out"
    with staged_folder(out) as staging:
        for name in ("a.stl", "b.json"):
            (staging / name).write_text("old")
    (out / "notes.txt").write_text("mine")
    (out / "link").symlink_to("notes.txt")
    with staged_folder(out) as staging:
        (staging / "a.stl").write_text("new")
    assert _version_files(out) == {"a.stl": "new", "b.json": "old", "link": "mine", "notes.txt": "mine"}
    assert (out / "link").is_symlink()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_a_folder_moved_aside_by_a_killed_writer_is_put_back_or_dropped(tmp_path):
    dead = _dead_pid()
    retired = tmp_path / f".out.retired-{dead}"
    retired.mkdir()
    (retired / "a.stl").write_text("old")
    (retired / "notes.txt").write_text("mine")
    remove_dead_partials(tmp_path / "out")  # nothing took its place: it is the folder again
    assert _version_files(tmp_path / "out") == {"a.stl": "old", "notes.txt": "mine"}
    retired.mkdir()
    (retired / "a.stl").write_text("older")
    with staged_folder(tmp_path / "out") as staging:  # the folder exists: the moved-aside one goes
        (staging / "a.stl").write_text("new")
    assert _version_files(tmp_path / "out") == {"a.stl": "new", "notes.txt": "mine"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_a_folder_that_cannot_be_renamed_gets_the_files_one_by_one(tmp_path, monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    real_replace = os.replace

    def mount_point(source, destination):
        if os.fspath(source) == os.fspath(out):
            raise OSError(16, "Device or resource busy", os.fspath(source))
        return real_replace(source, destination)

    monkeypatch.setattr(os, "replace", mount_point)
    with staged_folder(out) as staging:
        (staging / "a.stl").write_text("new")
    assert _version_files(out) == {"a.stl": "new", "notes.txt": "mine"}


REWRITER = """
import sys
from pathlib import Path
from mss.files import staged_folder
out = Path(sys.argv[1])
for version in range(10**6):
    with staged_folder(out) as staging:
        for index in range(50):
            (staging / f"map_{index}.stl").write_text(str(version))
"""


def test_a_folder_rewritten_and_killed_at_any_moment_is_one_version_whole(tmp_path):
    """SIGKILL a writer that keeps replacing a folder: what is left is one build, whole."""
    import random
    import signal
    import time

    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    shuffle = random.Random(0)
    for _ in range(6):
        writer = subprocess.Popen([sys.executable, "-c", REWRITER, str(out)], env=env)
        time.sleep(0.3 + shuffle.random() * 0.5)
        writer.send_signal(signal.SIGKILL)
        writer.wait()
        remove_dead_partials(out)
        files = _version_files(out)
        assert files.pop("notes.txt") == "mine"
        assert len(files) == 50 and len(set(files.values())) == 1, sorted(set(files.values()))
        assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
