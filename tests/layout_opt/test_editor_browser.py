"""The editor in a real browser: headless Chromium (Debian's, driven by Playwright) loads the page,
reads the volume, types a new x for an obstacle and sees the volume `evaluate` gives.

Skipped, with the reason, when Chromium or Playwright is absent outside CI; in CI (CI=true) a
missing browser is a failure, since `.ci/run` installs it.
"""

import os
import shutil

import pytest

from layout_opt.editor import Editor
from mss.evaluate import evaluate
from mss.scene import load_scene
from tests.helpers import write_scene

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist"]
PAGE_TIMEOUT_MS = 120_000  # software WebGL on a shared 2-core machine: the first load takes 10-40 s


def _browser_or_skip():
    missing = []
    if not (os.path.exists(CHROMIUM) or shutil.which("chromium")):
        missing.append(f"no Chromium at {CHROMIUM} (apt-get install -y chromium)")
    try:
        import playwright.sync_api  # noqa: F401
    except ModuleNotFoundError:
        missing.append("playwright is not installed (pip install '.[test]')")
    if missing:
        reason = "; ".join(missing)
        if os.environ.get("CI") == "true":
            pytest.fail(f"CI must run the browser test: {reason}")
        pytest.skip(reason)
    from playwright.sync_api import sync_playwright

    return sync_playwright


def test_the_page_shows_the_volume_and_follows_a_typed_field(tmp_path):
    sync_playwright = _browser_or_skip()
    scene = load_scene(write_scene(tmp_path))
    before = evaluate(scene).volumes["feasible"]
    moved = scene.with_obstacle_pose("block", (1.75, 2.5, 0.0), scene.obstacle("block").pose.rpy)
    after = evaluate(moved).volumes["feasible"]
    assert f"{before:.3f}" != f"{after:.3f}"
    editor = Editor(scene, port=0)
    try:
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch(executable_path=CHROMIUM if os.path.exists(CHROMIUM) else shutil.which("chromium"), args=CHROMIUM_ARGS)
            try:
                page = browser.new_page(viewport={"width": 900, "height": 700})
                page.goto(editor.url)
                page.get_by_text(f"feasible volume: {before:.3f} m^3").wait_for(timeout=PAGE_TIMEOUT_MS)
                field = page.get_by_label("x [m]").first  # the first obstacle's (block's) folder is open
                assert field.input_value() == "3"
                field.fill("1.75")
                field.press("Enter")
                page.get_by_text(f"feasible volume: {after:.3f} m^3").wait_for(timeout=PAGE_TIMEOUT_MS)
            finally:
                browser.close()
        update = editor.session.wait_idle()
        assert update.scene == moved and update.maps.volumes["feasible"] == after
    finally:
        editor.close()
