"""The floor plan of an exported layout: a top view of the lab as a PNG (matplotlib, Agg).

It shows the workspace box, every obstacle's footprint (the union of its triangles projected
on the floor), the original position of each moved obstacle as a dashed outline and its new one
filled, with an arrow from its old to its new pose origin (the move `report.md` gives in
words; the origins are marked +), the pulleys (original hollow, new filled, with arrows), the
experiment's required points (stars: green feasible, red not), and the feasible workspace shaded
per xy column by the share of the column's height at which D is feasible. Colours of moved
obstacles match the rerun recording.
"""

import io

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import shapely  # noqa: E402
from matplotlib.patches import PathPatch, Rectangle  # noqa: E402
from matplotlib.path import Path as MplPath  # noqa: E402

from mss import FeasibilityMaps  # noqa: E402
from mss import Obstacle, Scene  # noqa: E402

from .colours import obstacle_colour  # noqa: E402

MOVE_TOLERANCE = 5e-4  # m (and rad): below this an obstacle or pulley counts as not moved
FIXED_FILL = "#b9b9b9"
PULLEY_COLOUR = "#c0392b"


def footprint(obstacle: Obstacle):
    """The obstacle's outline on the floor (shapely Polygon or MultiPolygon) [m]."""
    mesh = obstacle.world_mesh()
    triangles = np.asarray(mesh.vertices)[np.asarray(mesh.faces)][:, :, :2]
    u, v = triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0]
    areas = 0.5 * np.abs(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0])
    polygons = shapely.polygons(triangles[areas > 1e-10])
    return shapely.union_all(polygons, grid_size=1e-4).buffer(0)


def shape_patch(shape, **style) -> PathPatch:
    """A matplotlib patch of a shapely (multi)polygon, holes included."""
    vertices, codes = [], []
    for polygon in getattr(shape, "geoms", [shape]):
        for ring in [polygon.exterior, *polygon.interiors]:
            xy = np.asarray(ring.coords)
            vertices.extend(xy)
            codes.extend([MplPath.MOVETO] + [MplPath.LINETO] * (len(xy) - 2) + [MplPath.CLOSEPOLY])
    return PathPatch(MplPath(np.array(vertices), codes), **style)


def usable_height_share(maps: FeasibilityMaps) -> np.ndarray:
    """(nx, ny): per xy column of the grid, the feasible share of its grid points (0-1)."""
    return maps.feasible.reshape(maps.grid.shape).mean(axis=2)


def _moved(before: Obstacle, after: Obstacle) -> bool:
    return not np.allclose(before.pose.xyz + before.pose.rpy, after.pose.xyz + after.pose.rpy, rtol=0, atol=MOVE_TOLERANCE)


def floorplan_png(baseline: Scene, layout: Scene, maps: FeasibilityMaps, title: str, subtitle: str = "", required=None) -> bytes:
    """The PNG bytes of `floorplan_figure`."""
    fig = floorplan_figure(baseline, layout, maps, title, subtitle, required)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    plt.close(fig)
    return buffer.getvalue()


def floorplan_figure(baseline: Scene, layout: Scene, maps: FeasibilityMaps, title: str, subtitle: str = "", required=None):
    """The floor plan of `layout` (moves relative to `baseline`; `maps` of `layout`) as a
    matplotlib figure; `required`: (points (N, 3) [m], feasible (N,) bool) to draw, or None."""
    fig, ax = plt.subplots(figsize=(11, 9), dpi=130)
    grid = maps.grid
    share = usable_height_share(maps)
    x_edges = np.concatenate([grid.axes[0] - grid.spacing[0] / 2, [grid.axes[0][-1] + grid.spacing[0] / 2]])
    y_edges = np.concatenate([grid.axes[1] - grid.spacing[1] / 2, [grid.axes[1][-1] + grid.spacing[1] / 2]])
    x_edges = np.clip(x_edges, grid.box_min[0], grid.box_max[0])
    y_edges = np.clip(y_edges, grid.box_min[1], grid.box_max[1])
    shading = ax.pcolormesh(x_edges, y_edges, share.T, cmap="Greens", vmin=0.0, vmax=1.0, shading="flat", zorder=1)
    height = grid.box_max[2] - grid.box_min[2]
    bar = fig.colorbar(shading, ax=ax, fraction=0.04, pad=0.02, format=lambda v, _: f"{v:.0%}")
    bar.set_label(f"usable height: feasible share of each column of D positions (z {grid.box_min[2]:.2f} to {grid.box_max[2]:.2f} m, {height:.2f} m)")
    ax.add_patch(Rectangle(grid.box_min[:2], *(grid.box_max[:2] - grid.box_min[:2]), fill=False, edgecolor="#333333",
                           linewidth=1.6, zorder=2, label="workspace (D positions)"))

    originals = {o.name: o for o in baseline.obstacles}
    everything = [np.array([grid.box_min[:2], grid.box_max[:2]])]
    moved_labelled = fixed_labelled = False
    for index, obstacle in enumerate(layout.obstacles):
        shape = footprint(obstacle)
        everything.append(np.array(shape.bounds).reshape(2, 2))
        original = originals.get(obstacle.name)
        centre = np.asarray(shape.centroid.coords[0])
        if original is not None and _moved(original, obstacle):
            colour = np.array(obstacle_colour(index)) / 255
            old_shape = footprint(original)
            everything.append(np.array(old_shape.bounds).reshape(2, 2))
            ax.add_patch(shape_patch(old_shape, fill=False, edgecolor=colour, linestyle="--", linewidth=1.8, zorder=3,
                                label=None if moved_labelled else "original position (dashed)"))
            ax.add_patch(shape_patch(shape, facecolor=colour, alpha=0.85, edgecolor="black", linewidth=1.0, zorder=4,
                                label=None if moved_labelled else "new position (filled)"))
            start, end = np.array(original.pose.xyz[:2]), np.array(obstacle.pose.xyz[:2])
            ax.plot(*np.array([start, end]).T, marker="+", markersize=11, markeredgewidth=1.8, color="black", linestyle="none",
                    zorder=6, label=None if moved_labelled else "pose origin, old and new")
            if np.linalg.norm(end - start) > 0.02:
                ax.annotate("", xy=end, xytext=start, zorder=6,
                            arrowprops=dict(arrowstyle="-|>", color="black", linewidth=1.8, shrinkA=0, shrinkB=0, mutation_scale=18))
            moved_labelled = True
            weight = "bold"
        else:
            ax.add_patch(shape_patch(shape, facecolor=FIXED_FILL, alpha=0.9, edgecolor="#555555", linewidth=1.0, zorder=4,
                                hatch="//", label=None if fixed_labelled else "fixed obstacle"))
            fixed_labelled = True
            weight = "normal"
        ax.annotate(obstacle.name, xy=centre, xytext=(0, -14 if weight == "bold" else 10), textcoords="offset points",
                    ha="center", va="center", fontsize=9, fontweight=weight, zorder=8,
                    bbox=dict(boxstyle="round,pad=0.2", facecolor="white", edgecolor="none", alpha=0.8))

    before = {p.name: np.array(p.position) for p in baseline.mss.pulleys}
    any_moved = any(not np.allclose(before.get(p.name, p.position), p.position, rtol=0, atol=MOVE_TOLERANCE) for p in layout.mss.pulleys)
    new_label = "pulley, new position" if any_moved else "pulley"
    for pulley in layout.mss.pulleys:
        new = np.array(pulley.position)
        old = before.get(pulley.name, new)
        everything.append(np.array([new[:2], old[:2]]))
        moved = not np.allclose(old, new, rtol=0, atol=MOVE_TOLERANCE)
        if moved:
            ax.plot(*old[:2], marker="o", markersize=10, markerfacecolor="none", markeredgecolor=PULLEY_COLOUR, markeredgewidth=1.8,
                    linestyle="none", zorder=7, label=None if "pulley, original" in _labels(ax) else "pulley, original")
            if np.linalg.norm(new[:2] - old[:2]) > 0.02:
                ax.annotate("", xy=new[:2], xytext=old[:2], zorder=7,
                            arrowprops=dict(arrowstyle="-|>", color=PULLEY_COLOUR, linewidth=1.5, shrinkA=0, shrinkB=4, mutation_scale=12))
        ax.plot(*new[:2], marker="o", markersize=10, color=PULLEY_COLOUR, linestyle="none", zorder=7,
                label=None if new_label in _labels(ax) else new_label)
        text = f"{pulley.name}  z {new[2]:.2f} m"
        if moved and abs(new[2] - old[2]) > MOVE_TOLERANCE:
            text = f"{pulley.name}  z {old[2]:.2f} \u2192 {new[2]:.2f} m"
        inward = new[0] > (grid.box_min[0] + grid.box_max[0]) / 2  # label towards the middle, away from the edges
        ax.annotate(text, xy=new[:2], xytext=(-8 if inward else 8, 9), textcoords="offset points", ha="right" if inward else "left",
                    fontsize=9, color=PULLEY_COLOUR, zorder=8, bbox=dict(boxstyle="round,pad=0.2", facecolor="white", edgecolor="none", alpha=0.8))

    if required is not None and len(required[0]):
        points, feasible = np.asarray(required[0], float), np.asarray(required[1], bool)
        for ok, colour, label in ((True, "#1e8449", "required point, feasible"), (False, "#c0392b", "required point, NOT feasible")):
            if (feasible == ok).any():
                ax.plot(*points[feasible == ok, :2].T, marker="*", markersize=15, color=colour, markeredgecolor="black",
                        linestyle="none", zorder=9, label=label)
        for point in points:
            ax.annotate(f"z {point[2]:.2f} m", xy=point[:2], xytext=(9, -10), textcoords="offset points", fontsize=8, zorder=9)
        everything.append(points[:, :2])

    corners = np.concatenate(everything)
    low, high = corners.min(axis=0) - 0.5, corners.max(axis=0) + 0.5
    ax.set_xlim(low[0], high[0])
    ax.set_ylim(low[1], high[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x [m] (lab frame)")
    ax.set_ylabel("y [m]")
    ax.grid(True, color="#dddddd", linewidth=0.6, zorder=0)
    ax.set_axisbelow(True)
    ax.set_title(title + (f"\n{subtitle}" if subtitle else ""), fontsize=11)
    ax.legend(loc="upper left", bbox_to_anchor=(0.0, -0.07), ncol=4, fontsize=9, frameon=False)
    fig.tight_layout()
    return fig


def _labels(ax) -> list[str]:
    return [line.get_label() for line in ax.get_lines()]
