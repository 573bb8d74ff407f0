"""Reproduce the paper's findings (sec. 5) on the bundled lab scene.

The paper reports that the collision map W_c blocks a large volume in the *lower* part of the
workspace, and the force map W_f a region in the *upper* part that reaches the lateral
boundaries. This script evaluates `scenes/oos_lab`, prints the mean heights of W_c and W_f
against the workspace mid-height, whether W_f touches each lateral face of the box, and draws
both maps (vertical slices and a top view) to `experiments/figures/paper_findings.png`.

Run: python experiments/paper_findings.py [SCENE] [--out PNG]
"""

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from mss.evaluate import evaluate  # noqa: E402
from mss.scene import load_scene  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
DEFAULT_SCENE = REPO / "scenes" / "oos_lab" / "scene.yaml"
DEFAULT_FIGURE = REPO / "experiments" / "figures" / "paper_findings.png"


def findings(maps) -> dict:
    """Mean heights [m] of W_c and W_f, the mid-height, and the lateral faces W_f reaches."""
    points, grid = maps.points, maps.grid
    w_c, w_f = ~maps.collision_free, ~maps.force_feasible
    mid = (grid.box_min[2] + grid.box_max[2]) / 2
    faces = {
        "x_min": np.isclose(points[:, 0], grid.box_min[0]),
        "x_max": np.isclose(points[:, 0], grid.axes[0][-1]),
        "y_min": np.isclose(points[:, 1], grid.box_min[1]),
        "y_max": np.isclose(points[:, 1], grid.axes[1][-1]),
    }
    return {
        "mid_height": float(mid),
        "w_c_mean_height": float(points[w_c, 2].mean()),
        "w_f_mean_height": float(points[w_f, 2].mean()),
        "w_f_reaches": {face: bool((w_f & on_face).any()) for face, on_face in faces.items()},
        "volumes": maps.volumes,
    }


def draw(maps, scene, path: Path) -> None:
    grid = maps.grid
    nx, ny, nz = grid.shape
    x, y, z = grid.axes
    w_c = (~maps.collision_free).reshape(grid.shape)
    w_f = (~maps.force_feasible).reshape(grid.shape)
    category = np.where(w_c & w_f, 3, np.where(w_f, 2, np.where(w_c, 1, 0)))
    colours = matplotlib.colors.ListedColormap(["#f7f7f7", "#d95f02", "#1b9e77", "#7570b3"])
    labels = ["feasible", "W_c (collision)", "W_f (force)", "both"]
    fig, axes = plt.subplots(1, 3, figsize=(16, 5.2), constrained_layout=True)
    extent_xz = [x[0], x[-1], z[0], z[-1]]
    for ax, (title, plane) in zip(axes[:2], [(f"vertical slice y = {y[ny // 2]:.2f} m", category[:, ny // 2, :].T),
                                              (f"vertical slice x = {x[nx // 2]:.2f} m", category[nx // 2, :, :].T)]):
        extent = extent_xz if "y =" in title else [y[0], y[-1], z[0], z[-1]]
        ax.imshow(plane, origin="lower", extent=extent, cmap=colours, vmin=0, vmax=3, aspect="auto", interpolation="nearest")
        ax.axhline((z[0] + z[-1]) / 2, color="k", lw=0.8, ls="--")
        ax.set_title(title)
        ax.set_xlabel("x [m]" if "y =" in title else "y [m]")
        ax.set_ylabel("z [m] (D)")
    blocked_height = (w_c.sum(axis=2) / nz).T
    image = axes[2].imshow(blocked_height, origin="lower", extent=[x[0], x[-1], y[0], y[-1]], cmap="Oranges", vmin=0, vmax=1)
    for obstacle in scene.obstacles:
        hull = obstacle.world_mesh().vertices[:, :2]
        lo, hi = hull.min(axis=0), hull.max(axis=0)
        axes[2].add_patch(plt.Rectangle(lo, *(hi - lo), fill=False, ec="k", lw=0.8))
        axes[2].text(*(lo + hi) / 2, obstacle.name, fontsize=7, ha="center", va="center")
    pulleys = scene.mss.pulley_positions
    axes[2].plot(pulleys[:, 0], pulleys[:, 1], "k^", ms=8)
    axes[2].set_xlim(pulleys[:, 0].min() - 0.2, pulleys[:, 0].max() + 0.2)
    axes[2].set_ylim(pulleys[:, 1].min() - 0.2, pulleys[:, 1].max() + 0.2)
    axes[2].set_title("top view: share of each column's height in W_c")
    axes[2].set_xlabel("x [m]")
    axes[2].set_ylabel("y [m]")
    fig.colorbar(image, ax=axes[2], label="blocked share of the column")
    handles = [plt.Rectangle((0, 0), 1, 1, color=colours(i)) for i in range(4)]
    axes[0].legend(handles, labels, loc="upper right", fontsize=8)
    v = maps.volumes
    fig.suptitle(f"{scene.name}: W_c {v['collision_infeasible']:.1f} m³, W_f {v['force_infeasible']:.1f} m³, "
                 f"feasible {v['feasible']:.1f} of {v['workspace']:.2f} m³ (dashed: mid-height)")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scene", nargs="?", type=Path, default=DEFAULT_SCENE)
    parser.add_argument("--out", type=Path, default=DEFAULT_FIGURE)
    args = parser.parse_args()
    scene = load_scene(args.scene)
    maps = evaluate(scene)
    result = findings(maps)
    print(f"mid-height of the workspace: {result['mid_height']:.3f} m")
    print(f"mean height of W_c: {result['w_c_mean_height']:.3f} m ({'below' if result['w_c_mean_height'] < result['mid_height'] else 'above'} mid-height)")
    print(f"mean height of W_f: {result['w_f_mean_height']:.3f} m ({'above' if result['w_f_mean_height'] > result['mid_height'] else 'below'} mid-height)")
    print("W_f reaches the lateral faces: " + ", ".join(f"{face} {'yes' if hit else 'no'}" for face, hit in result["w_f_reaches"].items()))
    draw(maps, scene, args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
