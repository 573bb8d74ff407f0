"""Two layouts side by side: their volumes, and where B gains or loses feasible positions of D.

A side is a scene file, or a candidate of a run: `RUN_DIR:ID`, or `RUN_DIR` for the run's best.
Both must share the workspace grid (box and spacing), so that their maps compare point by point.
`write_comparison` writes into a folder:

    comparison.json      what each side is, both volumes, the gained and lost volumes and counts
    gained_feasible.stl  closed mesh around the grid points feasible in B but not in A (lab frame, m)
    lost_feasible.stl    the same around the points feasible in A but not in B
    difference.png       top view: per xy column, the share of its height B gains (green) or loses
                         (red); B's obstacles filled, A's where they differ dashed
"""

import io
from pathlib import Path
from typing import NamedTuple

import numpy as np

from mss import Scene, load_scene

from .errors import ComparisonError

FILES = ("comparison.json", "gained_feasible.stl", "lost_feasible.stl", "difference.png")


class Side(NamedTuple):
    given: str  # as written on the command line
    what: str  # in words: "scene FILE" or "candidate ID of run RUN_DIR"
    scene: Scene


class Comparison(NamedTuple):
    a: Side
    b: Side
    maps_a: object  # mss.evaluate.FeasibilityMaps (imported when evaluating, after the input is checked)
    maps_b: object

    @property
    def gained(self) -> np.ndarray:
        """(N,) bool: grid points feasible in B and not in A."""
        return self.maps_b.feasible & ~self.maps_a.feasible

    @property
    def lost(self) -> np.ndarray:
        return self.maps_a.feasible & ~self.maps_b.feasible

    def result(self) -> dict:
        """What comparison.json holds (and `compare --json` prints)."""
        box = self.maps_a.grid.box_volume
        return {
            "a": {"given": self.a.given, "what": self.a.what, "volume_m3": self.maps_a.volumes},
            "b": {"given": self.b.given, "what": self.b.what, "volume_m3": self.maps_b.volumes},
            "gained_feasible": {"volume_m3": box * float(self.gained.mean()), "points": int(self.gained.sum())},
            "lost_feasible": {"volume_m3": box * float(self.lost.mean()), "points": int(self.lost.sum())},
        }


def read_side(text: str, role: str, known=()) -> Side:
    """The layout named by `text` (a scene file, RUN_DIR or RUN_DIR:ID); `role` "A" or "B" for
    messages; a scene file's meshes of the same bytes as a body in `known` reuse it."""
    path = Path(text)
    if path.is_file():
        return Side(text, f"scene {text}", load_scene(path, known=known))
    run_text, _, id_text = text.rpartition(":")
    if path.is_dir():
        run_dir, candidate_id = path, None
    elif run_text and id_text.isdigit() and Path(run_text).is_dir():
        run_dir, candidate_id = Path(run_text), int(id_text)
    else:
        raise ComparisonError(f"{role}: '{text}' is neither a scene file nor RUN_DIR or RUN_DIR:ID of an optimise run")
    from .export import choose_candidate
    from .run_dir import open_run

    view = open_run(run_dir)
    candidate = choose_candidate(view, candidate_id)
    return Side(text, f"candidate {candidate.id} of run {run_dir}", view.layout(candidate))


def compare(a: Side, b: Side) -> Comparison:
    """Evaluate both sides; refused (ComparisonError) unless they share the workspace grid."""
    from mss import evaluate_scene

    grids = [(tuple(s.scene.workspace.min), tuple(s.scene.workspace.max), tuple(s.scene.workspace.spacing)) for s in (a, b)]
    if grids[0] != grids[1]:
        raise ComparisonError(
            f"{b.given}: workspace (min, max, spacing) {grids[1]} differs from {a.given}'s {grids[0]}; "
            "compare needs both on the same grid: give them the same workspace"
        )
    return Comparison(a, b, evaluate_scene(a.scene), evaluate_scene(b.scene))


def write_comparison(comparison: Comparison, out) -> dict:
    """The files of the module docstring, built whole and swapped into `out`; returns the result."""
    from mss import map_mesh, staged_folder, write_atomic, write_stl

    from .evaluation_files import json_bytes

    result = comparison.result()
    grid = comparison.maps_a.grid
    with staged_folder(out) as staging:
        write_atomic(staging / "comparison.json", json_bytes(result))
        write_stl(map_mesh(grid, comparison.gained), staging / "gained_feasible.stl")
        write_stl(map_mesh(grid, comparison.lost), staging / "lost_feasible.stl")
        write_atomic(staging / "difference.png", difference_png(comparison, result))
    return result


def difference_png(comparison: Comparison, result: dict) -> bytes:
    """The top view of where B gains and loses feasible positions (see the module docstring)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    from .floorplan import footprint, shape_patch

    grid = comparison.maps_a.grid
    change = (comparison.gained.astype(float) - comparison.lost).reshape(grid.shape).mean(axis=2)
    fig, ax = plt.subplots(figsize=(11, 9), dpi=110)
    edges = [np.clip(np.concatenate([axis - step / 2, [axis[-1] + step / 2]]), low, high)
             for axis, step, low, high in zip(grid.axes[:2], grid.spacing[:2], grid.box_min[:2], grid.box_max[:2])]
    shading = ax.pcolormesh(*edges, change.T, cmap="RdYlGn", vmin=-1.0, vmax=1.0, shading="flat", zorder=1)
    bar = fig.colorbar(shading, ax=ax, fraction=0.04, pad=0.02, format=lambda v, _: f"{v:+.0%}")
    bar.set_label("share of each column of D positions that B gains (+, green) or loses (-, red)")
    ax.add_patch(Rectangle(grid.box_min[:2], *(grid.box_max[:2] - grid.box_min[:2]), fill=False, edgecolor="#333333", linewidth=1.4, zorder=2))
    before = {o.name: o for o in comparison.a.scene.obstacles}
    for obstacle in comparison.b.scene.obstacles:
        ax.add_patch(shape_patch(footprint(obstacle), facecolor="#9a9a9a", alpha=0.8, edgecolor="black", zorder=4))
        old = before.get(obstacle.name)
        if old is not None and old.pose != obstacle.pose:
            ax.add_patch(shape_patch(footprint(old), fill=False, edgecolor="black", linestyle="--", linewidth=1.4, zorder=4))
    for side, marker in ((comparison.a, "o"), (comparison.b, "x")):
        pulleys = side.scene.mss.pulley_positions
        ax.plot(*pulleys[:, :2].T, marker=marker, markersize=9, linestyle="none", color="#c0392b", zorder=5,
                label=f"pulleys of {'A' if side is comparison.a else 'B'}", markerfacecolor="none")
    gained, lost = result["gained_feasible"], result["lost_feasible"]
    volume_a, volume_b = result["a"]["volume_m3"]["feasible"], result["b"]["volume_m3"]["feasible"]
    ax.set_title(
        f"A: {comparison.a.what}\nB: {comparison.b.what}\nfeasible {volume_a:.2f} \u2192 {volume_b:.2f} m\u00b3: "
        f"B gains {gained['volume_m3']:.2f} m\u00b3, loses {lost['volume_m3']:.2f} m\u00b3 (obstacles of B filled, of A dashed where moved)",
        fontsize=10,
    )
    ax.set_aspect("equal")
    ax.set_xlabel("x [m] (lab frame)")
    ax.set_ylabel("y [m]")
    ax.legend(loc="upper left", bbox_to_anchor=(0.0, -0.07), ncol=2, fontsize=9, frameon=False)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    plt.close(fig)
    return buffer.getvalue()
