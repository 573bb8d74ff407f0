"""Grid volumes of W_c against the exact collision map, and what the exact map costs.

Run: python experiments/exact_map_convergence.py [--scene scenes/oos_lab/scene.yaml]
         [--spacings 0.5 0.25 0.125 0.0625 0.03125] [--check-reference] [--out FIGURE.png]

For the scene (default: the bundled lab) it builds the exact map (`mss.exact_map`), then the grid
volume of W_c (fast path `mss.collision.collisions`) on cubic grids of each spacing and on the
scene's own grid, and plots |grid - exact| against the spacing (log-log) with the grid volumes
beside the exact one. It prints the timings measured in this run: the exact map cold (decomposing
the meshes) and warm (decomposition cached, as for a moved obstacle), against the grid fast path
on the scene's grid (best of 5, warm). With --check-reference it also compares the exact map's
inside/outside with the FCL reference at the scene's grid points more than 1 mm from its
surface (about a minute on the bundled lab).
"""

import argparse
import time
from pathlib import Path

import matplotlib
import matplotlib.ticker

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from mss.collision import collisions  # noqa: E402
from mss.collision import collisions_reference  # noqa: E402
from mss.exact_map import exact_collision_map  # noqa: E402
from mss.grid import workspace_grid  # noqa: E402
from mss.scene import load_scene  # noqa: E402
from mss.timing import timed  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
DEFAULT_SCENE = REPO / "scenes" / "oos_lab" / "scene.yaml"
DEFAULT_FIGURE = REPO / "experiments" / "figures" / "exact_map_convergence.png"
SURFACE_BAND = 1e-3  # [m]


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", type=Path, default=DEFAULT_SCENE)
    parser.add_argument("--spacings", type=float, nargs="+", default=[0.5, 0.25, 0.125, 0.0625, 0.03125])
    parser.add_argument("--check-reference", action="store_true", help="compare with the FCL reference at the scene's grid points")
    parser.add_argument("--out", type=Path, default=DEFAULT_FIGURE)
    args = parser.parse_args(argv)
    scene = load_scene(args.scene)

    start = time.perf_counter()  # cold: this process has decomposed no mesh yet
    exact = exact_collision_map(scene)
    cold = time.perf_counter() - start
    warm_map, warm, _ = timed(lambda: exact_collision_map(scene), repeats=1)
    grid = workspace_grid(scene.workspace)
    collisions(scene, grid.points)  # build the fast path's per-mesh caches
    grid_result, grid_best, grid_median = timed(lambda: collisions(scene, grid.points), repeats=5)
    scene_grid_volume = grid.volume(~grid_result.collision_free)

    print(f"scene {scene.name}: exact W_c volume {exact.volume:.5f} m^3, mesh {len(exact.mesh.faces)} triangles, watertight {exact.mesh.is_watertight}")
    print(f"  pieces: {exact.pieces}")
    print("  stated excess [m]: " + ", ".join(f"{k} {v:.2e}" for k, v in exact.excess.items()))
    print("  D-space bound of the cable shadows [m]: " + ", ".join(f"cable {k} {v:.2e}" for k, v in exact.d_space_bound.items()))
    print("  stages cold [s]: " + ", ".join(f"{k} {v:.2f}" for k, v in exact.timings.items()))
    print("  stages warm [s]: " + ", ".join(f"{k} {v:.2f}" for k, v in warm_map.timings.items()))
    print(f"timing: exact map cold {cold:.1f} s, warm {warm:.1f} s; grid fast path on {grid.count} points "
          f"best {grid_best * 1e3:.1f} ms (median {grid_median * 1e3:.1f} ms): exact/grid = {warm / grid_best:.0f}x")

    rows = []
    for spacing in args.spacings:
        cubic = workspace_grid(scene.workspace.model_copy(update={"spacing": (spacing,) * 3}))
        start = time.perf_counter()
        free = collisions(scene, cubic.points).collision_free
        seconds = time.perf_counter() - start
        volume = cubic.volume(~free)
        rows.append((spacing, cubic.count, volume, seconds))
    print(f"{'spacing [m]':>12} {'points':>10} {'grid W_c [m^3]':>15} {'grid - exact':>13} {'relative':>9} {'seconds':>8}")
    for spacing, count, volume, seconds in rows:
        error = volume - exact.volume
        print(f"{spacing:12.5f} {count:10d} {volume:15.5f} {error:13.5f} {error / exact.volume:9.2%} {seconds:8.2f}")
    spacing_text = "/".join(f"{s:g}" for s in scene.workspace.spacing)
    print(f"{'scene ' + spacing_text:>12} {grid.count:10d} {scene_grid_volume:15.5f} {scene_grid_volume - exact.volume:13.5f} "
          f"{(scene_grid_volume - exact.volume) / exact.volume:9.2%}")

    if args.check_reference:
        start = time.perf_counter()
        reference = collisions_reference(scene, grid.points)
        far = exact.surface_distance(grid.points) > SURFACE_BAND
        disagree = far & (exact.contains(grid.points) != ~reference.collision_free)
        print(f"reference check: {far.sum()} of {grid.count} grid points more than {SURFACE_BAND * 1e3:g} mm from the "
              f"map's surface, {disagree.sum()} disagree with FCL ({time.perf_counter() - start:.0f} s)")

    _plot(args.out, scene.name, exact.volume, rows, scene.workspace.spacing, scene_grid_volume)
    print(f"wrote {args.out}")


def _plot(path: Path, name: str, exact_volume: float, rows, scene_spacing, scene_grid_volume) -> None:
    spacing = np.array([r[0] for r in rows])
    volume = np.array([r[2] for r in rows])
    error = np.abs(volume - exact_volume)
    figure, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    left.loglog(spacing, error, "o-", label="|grid - exact|")
    left.loglog(spacing, error[0] * spacing / spacing[0], ":", color="grey", label="first order")
    left.set_xlabel("grid spacing [m]")
    left.set_ylabel("volume error [m^3]")
    left.set_title(f"{name}: W_c grid volume error")
    left.legend()
    left.grid(True, which="both", alpha=0.3)
    right.semilogx(spacing, volume, "o-", label="grid (cubic)")
    right.axhline(exact_volume, color="k", label=f"exact map {exact_volume:.3f} m^3")
    mean_spacing = float(np.prod(scene_spacing)) ** (1 / 3)  # same number of points per volume
    right.plot([mean_spacing], [scene_grid_volume], "s", label="scene grid " + "/".join(f"{s:g}" for s in scene_spacing))
    right.set_xlabel("grid spacing [m]")
    right.set_ylabel("W_c volume [m^3]")
    right.set_title("grid volumes and the exact volume")
    right.legend(loc="lower left", fontsize="small")
    right.grid(True, which="both", alpha=0.3)
    for axis in (left, right):
        axis.set_xticks(spacing, minor=False)
        axis.xaxis.set_minor_locator(matplotlib.ticker.NullLocator())
        axis.xaxis.set_major_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=120)
    plt.close(figure)


if __name__ == "__main__":
    main()
