"""`mss-layout check-path`: exit status and one-line reports, and --json (the check itself:
tests/mss/test_path_check.py)."""

import json

import numpy as np
import pytest

from layout_opt.cli import main
from mss.scene import save_scene
from tests.helpers import D1, D2, POLE, path_scene, write_file


@pytest.fixture
def pole_scene_file(tmp_path):
    path = tmp_path / "scene.yaml"
    save_scene(path_scene([POLE]), path)
    return path


def test_command_exit_status_and_one_line_reports(tmp_path, pole_scene_file, capsys):
    offset = 0.3
    rows = "\n".join(f"{x},{y},{z - offset}" for x, y, z in (D1, D2))
    bad_path = write_file(tmp_path / "bad.csv", "x,y,z\n" + rows + "\n")
    assert main(["check-path", str(pole_scene_file), str(bad_path)]) == 1  # rows are E by default
    out = capsys.readouterr().out
    assert out.startswith("INFEASIBLE:") and "move 1 of 1 (lines 2 -> 3)" in out and "cable p1" in out and "'pole'" in out
    as_d = write_file(tmp_path / "as_d.csv", "x,y,z\n" + "\n".join(f"{x},{y},{z}" for x, y, z in (D1, D2)) + "\n")
    assert main(["check-path", str(pole_scene_file), str(as_d), "--point", "D"]) == 1
    capsys.readouterr()
    good = write_file(tmp_path / "good.csv", "x,y,z,t\n1.0,1.0,0.7,0\n3.0,1.0,1.2,2\n")
    assert main(["check-path", str(pole_scene_file), str(good)]) == 0
    assert capsys.readouterr().out.startswith("OK:")
    broken = write_file(tmp_path / "broken.csv", "x,y,z\n1,2,3\n1,2,inf\n")
    assert main(["check-path", str(pole_scene_file), str(broken)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "broken.csv: line 3, column 'z'" in err
    assert main(["check-path", str(pole_scene_file), str(tmp_path / "missing.csv")]) == 2
    assert "file not found" in capsys.readouterr().err


def test_command_json_gives_one_result_object_on_stdout(tmp_path, pole_scene_file, capsys):
    as_d = write_file(tmp_path / "as_d.csv", "x,y,z\n" + "\n".join(f"{x},{y},{z}" for x, y, z in (D1, D2)) + "\n")
    assert main(["check-path", str(pole_scene_file), str(as_d), "--point", "D", "--json"]) == 1
    captured = capsys.readouterr()
    result = json.loads(captured.out)
    assert captured.err.startswith("INFEASIBLE:")
    assert (result["command"], result["exit_status"], result["feasible"], result["moves"]) == ("check-path", 1, False, 1)
    assert result["length_m"] == pytest.approx(np.linalg.norm(D2 - D1))
    assert result["first_infeasible_move"] == {"number": 1, "from_line": 2, "to_line": 3}
    assert {"cause": "cable", "pulley": "p1", "obstacle": "pole"}.items() <= result["problems"][0].items()
    assert main(["check-path", str(pole_scene_file), str(tmp_path / "missing.csv"), "--json"]) == 2
    refused = json.loads(capsys.readouterr().out)
    assert refused["exit_status"] == 2 and "file not found" in refused["error"]


def test_a_long_path_shows_its_progress_and_the_same_verdict(tmp_path, pole_scene_file, capsys, monkeypatch):
    import layout_opt.commands.check_path as command
    import mss.path_check

    rows = np.linspace((1.0, 1.0, 0.7), (3.0, 1.0, 1.2), 7)
    path = write_file(tmp_path / "long.csv", "x,y,z\n" + "".join(f"{x},{y},{z}\n" for x, y, z in rows))
    assert main(["check-path", str(pole_scene_file), str(path)]) == 0
    plain = capsys.readouterr().out
    assert "check-path:" not in plain
    monkeypatch.setattr(command, "LONG_PATH_MOVES", 6)
    monkeypatch.setattr(mss.path_check, "CHUNK_MOVES", 2)
    assert main(["check-path", str(pole_scene_file), str(path)]) == 0
    out = capsys.readouterr().out
    progress = [line for line in out.splitlines() if line.startswith("check-path:")]
    assert progress[0].startswith("check-path: 0/6 moves") and progress[-1].startswith("check-path: 6/6 moves (100%)")
    assert out.splitlines()[-1] == plain.strip()
