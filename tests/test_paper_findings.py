"""The paper's findings (sec. 5) hold on the bundled lab: W_c low, W_f high and reaching the sides."""

import importlib.util

from mss.evaluate import evaluate
from mss.scene import load_scene
from tests.helpers import BUNDLED_SCENE, REPO


def _script():
    spec = importlib.util.spec_from_file_location("paper_findings", REPO / "experiments" / "paper_findings.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_collision_map_low_force_map_high_and_lateral(tmp_path):
    script = _script()
    scene = load_scene(BUNDLED_SCENE)
    maps = evaluate(scene)
    result = script.findings(maps)
    assert result["w_c_mean_height"] < result["mid_height"] < result["w_f_mean_height"]
    assert all(result["w_f_reaches"].values())
    script.draw(maps, scene, tmp_path / "figure.png")
    assert (tmp_path / "figure.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
