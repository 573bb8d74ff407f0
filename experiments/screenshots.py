"""Screenshots of the two review pages, rendered in headless Chromium: the editor and a recording.

    python experiments/screenshots.py [--out experiments/figures] [--budget 8] [--pages editor recording]

1. `mss-layout edit` on the bundled lab with `relocate_satellite.yaml` (the probe put on a
   feasible point, so its cables show) -> `editor.png`.
2. A short satellite search with its recording (`--budget` candidates, in a temporary folder),
   served by `rerun --serve-web` and opened in its web viewer -> `recording.png`.

Chromium is Debian's (`/usr/bin/chromium`, WebGL in software through SwiftShader), driven by
Playwright; Chromium's own `--screenshot` would shoot before the WebGL pages have drawn. The
PNGs are reduced to 128 colours so that they stay small in the repository.
"""

import argparse
import os
import socket
import subprocess
import tempfile
import time
from pathlib import Path

from PIL import Image
from playwright.sync_api import sync_playwright

from layout_opt.cli import main as cli
from layout_opt.editor import Editor
from layout_opt.experiment import load_experiment

HERE = Path(__file__).resolve().parent
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist"]
VIEWPORT = {"width": 1280, "height": 800}
EDITOR_SETTLE_S = 8  # after the panel text is there, for the 3D view to finish drawing
RECORDING_SETTLE_S = 40  # the rerun web viewer in software WebGL (LIBRARY_NOTES: 20-40 s)
FEASIBLE_PROBE = (2.0, 1.5, 2.2)  # m, a feasible D of the bundled lab: cables clear of every obstacle


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def small_png(source: Path, target: Path) -> None:
    Image.open(source).convert("RGB").quantize(colors=128).save(target, optimize=True)


def shoot(browser, url: str, path: Path, ready_text: str | None, settle_s: float) -> None:
    page = browser.new_page(viewport=VIEWPORT)
    page.goto(url)
    if ready_text is not None:
        page.get_by_text(ready_text).first.wait_for(timeout=120_000)
    time.sleep(settle_s)
    page.add_style_tag(content=".mantine-Notifications-root { display: none; }")  # viser's notice about software WebGL
    page.screenshot(path=str(path), timeout=180_000)  # a frame in software WebGL on a busy machine can take long
    page.close()


def editor_page(browser, out: Path, work: Path) -> None:
    experiment, scene = load_experiment(HERE / "relocate_satellite.yaml")
    editor = Editor(scene, experiment, port=0)
    try:
        editor.session.wait_idle(120)
        editor.panel.probe.value = FEASIBLE_PROBE
        update = editor.session.wait_idle()
        print(f"editor: {update.maps.volumes['feasible']:.3f} m^3 feasible; probe: {update.probe.text()}")
        shoot(browser, editor.url, work / "editor.png", "feasible volume", EDITOR_SETTLE_S)
    finally:
        editor.close()
    small_png(work / "editor.png", out / "editor.png")


def recording_page(browser, out: Path, work: Path, budget: int) -> None:
    run_dir = work / "run"
    assert cli(["optimise", str(HERE / "relocate_satellite.yaml"), "--out", str(run_dir), "--budget", str(budget), "--workers", "1"]) == 0
    grpc, http = free_port(), free_port()
    env = os.environ | {"XDG_CONFIG_HOME": str(work / "config"), "XDG_DATA_HOME": str(work / "data")}
    viewer = subprocess.Popen(
        ["rerun", "--serve-web", "--bind", "127.0.0.1", "--port", str(grpc), "--web-viewer-port", str(http), "--renderer", "webgl",
         str(run_dir / "recording.rrd")], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )
    try:
        time.sleep(3)
        url = f"http://127.0.0.1:{http}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc}%2Fproxy&renderer=webgl"
        shoot(browser, url, work / "recording.png", None, RECORDING_SETTLE_S)
    finally:
        viewer.terminate()
        viewer.wait(timeout=30)
    small_png(work / "recording.png", out / "recording.png")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=HERE / "figures")
    parser.add_argument("--budget", type=int, default=8, help="candidates of the recorded search (default 8)")
    parser.add_argument("--pages", nargs="+", choices=("editor", "recording"), default=["editor", "recording"])
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="screenshots-") as folder, sync_playwright() as playwright:
        work = Path(folder)
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            if "editor" in args.pages:
                editor_page(browser, args.out, work)
            if "recording" in args.pages:
                recording_page(browser, args.out, work, args.budget)
        finally:
            browser.close()
    for name in (f"{page}.png" for page in args.pages):
        print(f"wrote {args.out / name} ({(args.out / name).stat().st_size // 1024} kB)")


if __name__ == "__main__":
    main()
