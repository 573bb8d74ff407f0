"""The workspace grid of D positions and volumes measured on it.

Rule (DESIGN.md): along each axis n = floor((max - min) / spacing + 1e-6) and the points are
min + k * spacing, k = 0..n; points in meshgrid "ij" order, x slowest. A set's volume is the
fraction of grid points in it times the box volume prod(max - min).

The points of a grid are built once per `WorkspaceGrid`, on first use, kept with it and handed out
read-only; a layout search evaluates the same grid thousands of times, and its `Evaluator` keeps
the grid.
"""

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .errors import SceneError

GRID_ROUNDING = 1e-6  # in steps: a spacing that divides the length within this gives both ends


@dataclass(frozen=True, eq=False)
class WorkspaceGrid:
    axes: tuple  # three 1-D arrays of coordinates [m]
    box_min: np.ndarray  # (3,) [m]
    box_max: np.ndarray  # (3,) [m]
    spacing: np.ndarray  # (3,) [m]

    @property
    def shape(self) -> tuple[int, int, int]:
        return tuple(len(axis) for axis in self.axes)

    @property
    def count(self) -> int:
        return int(np.prod(self.shape))

    @cached_property
    def points(self) -> np.ndarray:
        """(N, 3) grid points in "ij" order, x slowest (read-only, built once per grid)."""
        mesh = np.meshgrid(*(np.asarray(axis, dtype=float) for axis in self.axes), indexing="ij")
        points = np.stack([m.ravel() for m in mesh], axis=1)
        points.flags.writeable = False
        return points

    def __getstate__(self):
        """Pickled without its points (rebuilt on use): a worker's result stays small."""
        return {key: value for key, value in vars(self).items() if key != "points"}

    @property
    def box_volume(self) -> float:
        """[m^3] of the workspace box."""
        return float(np.prod(self.box_max - self.box_min))

    def volume(self, mask) -> float:
        """[m^3] of the set of grid points where `mask` (N,) is true."""
        mask = np.asarray(mask, dtype=bool)
        return self.box_volume * float(mask.sum()) / mask.size


def grid_counts(box_min, box_max, spacing) -> np.ndarray:
    """Number of points along each axis."""
    steps = np.floor((np.asarray(box_max, float) - np.asarray(box_min, float)) / np.asarray(spacing, float) + GRID_ROUNDING)
    return steps.astype(np.int64) + 1


def workspace_grid(workspace) -> WorkspaceGrid:
    """The grid of a `mss.scene.Workspace`."""
    box_min, box_max, spacing = (np.array(v, dtype=float) for v in (workspace.min, workspace.max, workspace.spacing))
    counts = grid_counts(box_min, box_max, spacing)
    axes = tuple(box_min[k] + np.arange(counts[k]) * spacing[k] for k in range(3))
    return WorkspaceGrid(axes, box_min, box_max, spacing)


DEFAULT_MAX_POINTS = 4_000_000  # fits this 2-core, 24 GB machine with room to spare


def check_grid_size(workspace, max_points: int, file) -> None:
    """Refuse a grid of more than `max_points` points, naming a spacing that fits."""
    steps = np.floor((np.subtract(workspace.max, workspace.min)) / np.asarray(workspace.spacing, float) + GRID_ROUNDING)
    total = float(np.prod(steps + 1))  # in floats: an absurd grid's count overflows int64 (and wraps)
    if total <= max_points:
        return
    factor = (total / max_points) ** (1 / 3)
    spacing = np.array(workspace.spacing) * factor
    while int(np.prod(grid_counts(workspace.min, workspace.max, spacing))) > max_points:
        spacing *= 1.01
    suggestion = ", ".join(f"{s:.3g}" for s in np.ceil(spacing * 1000) / 1000)
    count = f"{total:,.0f}" if total < 1e15 else f"{total:.3g}"
    raise SceneError(file, "workspace.spacing", f"the grid has {count} points, more than --max-points {max_points:,}",
                     f"use a spacing of at least [{suggestion}] m, or raise --max-points")
