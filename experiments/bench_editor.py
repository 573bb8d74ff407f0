"""Change-to-update latency of `mss-layout edit` for the satellite of the bundled lab, server-side.

    python experiments/bench_editor.py [--moves 40] [--seed 0]

The editor (with `relocate_satellite.yaml`) serves on a free port; random values within the
satellite's search bounds are typed into its number fields (x, y, yaw in turn), each waiting for
its update (evaluation, journal status, probe, maps, drawing and panel messages flushed); then
whole poses are sent as a drag sends them, one every 16 ms without waiting (coalesced). The latency is the editor's own measurement, from the
edit to its state shown. The reference beside it: a fresh `evaluate` plus the two map meshes per
pose (no reuse between poses), timed in the same run. The CPU time per typed edit (all threads
of the process) shows what an edit costs apart from waiting for a CPU on a shared machine.
"""

import argparse
import math
import statistics
import time
from pathlib import Path

import numpy as np

from layout_opt.editor import Editor
from layout_opt.experiment import load_experiment
from mss.evaluate import evaluate
from mss.maps import map_mesh
from mss.timing import timed

HERE = Path(__file__).resolve().parent
DRAG_INTERVAL = 0.016  # s, about one pose per frame at 60 Hz
SATELLITE = "mockup_satellite"


def random_poses(experiment, moves: int, seed: int) -> list[tuple[float, float, float]]:
    bounds = experiment.search.obstacles[SATELLITE]
    rng = np.random.default_rng(seed)
    return [tuple(float(rng.uniform(*b)) for b in (bounds.x, bounds.y, bounds.yaw)) for _ in range(moves)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--moves", type=int, default=40)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    experiment, scene = load_experiment(HERE / "relocate_satellite.yaml")
    poses = random_poses(experiment, args.moves, args.seed)
    editor = Editor(scene, experiment, port=0)
    try:
        editor.session.wait_idle(120)  # the first evaluation builds the per-mesh structures
        fields = editor.panel.obstacle_fields[SATELLITE]
        cpu = []  # [s] CPU time of the whole process (every thread) per typed edit
        for k, (x, y, yaw) in enumerate(poses):  # one field per move, x, y, yaw in turn
            axis = ("x", "y", "yaw")[k % 3]
            start = time.process_time()
            fields[axis].value = {"x": x, "y": y, "yaw": math.degrees(yaw)}[axis]
            editor.session.wait_idle()
            cpu.append(time.process_time() - start)
        one_at_a_time = list(editor.session.latencies)
        editor.session.latencies.clear()
        dropped = editor.session.coalesced
        for x, y, yaw in poses:
            editor._dragged_obstacle(SATELLITE, x, y, yaw)
            time.sleep(DRAG_INTERVAL)
        last = editor.session.wait_idle()
        dragged = list(editor.session.latencies)
        assert last.scene.obstacle(SATELLITE).pose.xyz[:2] == poses[-1][:2]
        coalesced = editor.session.coalesced - dropped
    finally:
        editor.close()

    def fresh(pose):
        layout = scene.with_obstacle_pose(SATELLITE, (pose[0], pose[1], 0.0), (0.0, 0.0, pose[2]))
        maps = evaluate(layout)
        map_mesh(maps.grid, ~maps.collision_free), map_mesh(maps.grid, ~maps.force_feasible)

    reference = statistics.median(timed(lambda: fresh(pose))[1] for pose in poses)
    median = statistics.median(one_at_a_time)
    print(f"bundled lab, {scene.workspace.spacing} m grid, {args.moves} satellite poses (seed {args.seed})")
    print(f"edit -> update shown, one field at a time: median {1e3 * median:.1f} ms, 90th percentile {1e3 * np.percentile(one_at_a_time, 90):.1f} ms")
    print(f"CPU time per typed edit (every thread of the process, what waiting for a busy CPU does not add): "
          f"median {1e3 * statistics.median(cpu):.1f} ms")
    print(f"dragged (a pose every {1e3 * DRAG_INTERVAL:.0f} ms): {len(dragged)} updates for {args.moves} poses "
          f"({coalesced} coalesced), median {1e3 * statistics.median(dragged):.1f} ms, last pose shown")
    print(f"reference, fresh evaluate + 2 map meshes per pose: median {1e3 * reference:.1f} ms; ratio {reference / median:.2f}x")


if __name__ == "__main__":
    main()
