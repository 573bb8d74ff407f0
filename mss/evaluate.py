"""One layout's feasibility over the workspace grid: the paper's simulator as one call.

`evaluate(scene)` computes every feasibility condition (`mss.conditions.CONDITIONS`) for every
grid position of D (fast path by default, or the per-point reference); meshes are made on demand
by `mss.maps`. `check_points`
does the same for any positions. `Evaluator` serves a layout search: it keeps the tension field
while the pulleys stay, and each obstacle's collision column while that obstacle stays.
"""

from collections import Counter, OrderedDict
from dataclasses import dataclass, field
from functools import partial
from typing import Callable, Literal

import numpy as np

from .collision import CollisionResult
from .conditions import CONDITIONS, condition, reported
from .grid import WorkspaceGrid, workspace_grid
from .kinematics import cables as cable_vectors
from .scene import Scene
from .tension import TensionResult
from .timing import Stopwatch

Method = Literal["fast", "reference"]
METHODS = ("fast", "reference")
Progress = Callable[[str, int, int], None]


@dataclass(frozen=True)
class PointFeasibility:
    """Each condition's result at N positions of D (`mss.conditions`), and what follows from them.

    `results` maps a condition's name to its result: "reachable" the (N,) bool mask, "force" the
    `TensionResult` (margin [N], limiting cable and bound), "collision" the `CollisionResult`
    (blocked (N, n_obstacles), blocking part and obstacle).
    """

    points: np.ndarray  # (N, 3) D positions [m]
    results: dict

    def ok(self, name: str) -> np.ndarray:
        """(N,) bool: condition `name` holds."""
        return condition(name).ok(self.results[name])

    @property
    def feasible(self) -> np.ndarray:
        """(N,) bool: every condition holds."""
        return np.logical_and.reduce([c.ok(self.results[c.name]) for c in CONDITIONS])

    @property
    def kinematic_ok(self) -> np.ndarray:
        return self.results["reachable"]

    @property
    def tension(self) -> TensionResult:
        return self.results["force"]

    @property
    def collision(self) -> CollisionResult:
        return self.results["collision"]

    @property
    def force_feasible(self) -> np.ndarray:
        return self.ok("force")

    @property
    def collision_free(self) -> np.ndarray:
        return self.ok("collision")

    @property
    def tension_margin(self) -> np.ndarray:
        return self.tension.margin


@dataclass(frozen=True)
class FeasibilityMaps(PointFeasibility):
    """`PointFeasibility` over the workspace grid (points in DESIGN.md order), with volumes.

    W_c = ~collision_free, W_f = ~force_feasible; `feasible` also needs `kinematic_ok`, so
    `infeasible` (~feasible) is W_c | W_f | the points the cables cannot reach.
    """

    grid: WorkspaceGrid
    obstacle_names: tuple[str, ...]
    pulley_names: tuple[str, ...]
    timings: dict = field(default_factory=dict, compare=False)  # stage -> seconds

    def masks(self) -> dict[str, np.ndarray]:
        """The set of each volume key (`mss.conditions.set_names`), as a mask (N,)."""
        feasible = self.feasible
        return {
            "workspace": np.ones(len(self.points), bool),
            **{c.set_name: ~c.ok(self.results[c.name]) for c in reported()},
            "infeasible": ~feasible,
            "feasible": feasible,
        }

    @property
    def counts(self) -> dict[str, int]:
        return {key: int(mask.sum()) for key, mask in self.masks().items()}

    @property
    def volumes(self) -> dict[str, float]:
        """[m^3] of each set, by the grid rule of DESIGN.md."""
        return {key: self.grid.volume(mask) for key, mask in self.masks().items()}

    @property
    def blocked_by(self) -> dict[str, int]:
        """Obstacle name -> number of grid points at which it touches the MSS."""
        return {name: int(self.collision.blocked[:, j].sum()) for j, name in enumerate(self.obstacle_names)}

    def arrays(self) -> dict[str, np.ndarray]:
        """Every per-point array by name (what `maps.npz` holds)."""
        arrays = {"points": self.points}
        arrays |= {c.mask_name: c.ok(self.results[c.name]) for c in CONDITIONS}
        arrays["feasible"] = self.feasible
        for c in CONDITIONS:
            arrays |= c.arrays(self.results[c.name])
        arrays["obstacle_names"] = np.array(self.obstacle_names, dtype=str)
        arrays["pulley_names"] = np.array(self.pulley_names, dtype=str)
        return arrays


def check_points(scene: Scene, points, method: Method = "fast", progress: Progress | None = None, _watch=None) -> PointFeasibility:
    """Feasibility of the MSS of `scene` with D at each of `points` (N, 3) [m].

    `method`: "fast" (vectorised) or "reference" (the paper's per-point FCL and LP; slow).
    `progress(stage, done, total)` is called during the reference method's per-point loops.
    """
    if method not in METHODS:
        raise ValueError(f"unknown method '{method}'; choose one of: {', '.join(METHODS)}")
    watch = _watch or Stopwatch()
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    cables = _cable_field(scene, points)
    results = {}
    for c in CONDITIONS:
        results[c.name] = c.check(scene, points, cables, method, progress)
        watch.lap(c.stage)
    return PointFeasibility(points, results)


def _cable_field(scene: Scene, points: np.ndarray):
    """A callable giving the cable lengths and directions at `points`, computed on first use."""
    field = []

    def cables():
        if not field:
            field.append(cable_vectors(scene.mss.pulley_positions, points))
        return field[0]

    return cables


def evaluate(scene: Scene, method: Method = "fast", progress: Progress | None = None) -> FeasibilityMaps:
    """Feasibility of every grid position of D in `scene` (see `check_points`)."""
    watch = Stopwatch()
    grid = workspace_grid(scene.workspace)
    watch.lap("grid")
    result = check_points(scene, grid.points, method, progress, watch)
    return _on_grid(scene, grid, result, watch.timings)


def _on_grid(scene: Scene, grid: WorkspaceGrid, result: PointFeasibility, timings: dict) -> FeasibilityMaps:
    return FeasibilityMaps(
        points=result.points,
        results=result.results,
        grid=grid,
        obstacle_names=tuple(o.name for o in scene.obstacles),
        pulley_names=tuple(p.name for p in scene.mss.pulleys),
        timings=timings,
    )


class Evaluator:
    """Fast-path evaluation of many layouts on one grid, reusing what did not change.

    Each condition says what its result depends on (`Condition.check_kept`): the tension field
    on the pulleys, limits and force only; the reachable mask on the pulleys and cable length
    limits; an obstacle's collision column on that obstacle and the MSS geometry only. All are
    kept (least recently used first out, `capacity` entries per condition; columns as int8), and
    so is the grid with its points; the result equals a fresh `evaluate`. `hits` counts reuses
    by kind.
    """

    def __init__(self, capacity: int = 64):
        self.capacity = capacity
        self._kept = {c.name: OrderedDict() for c in CONDITIONS}
        self._grids = OrderedDict()  # grid key -> WorkspaceGrid, whose points every layout shares
        self.hits = Counter()

    def _keep(self, store: OrderedDict, key, compute, counter: str | None = None):
        if key in store:
            store.move_to_end(key)
            if counter is not None:
                self.hits[counter] += 1
            return store[key]
        value = compute()
        store[key] = value
        if len(store) > self.capacity:
            store.popitem(last=False)
        return value

    def evaluate(self, scene: Scene) -> FeasibilityMaps:
        watch = Stopwatch()
        grid_key = (scene.workspace.min, scene.workspace.max, scene.workspace.spacing)
        grid = self._keep(self._grids, grid_key, lambda: workspace_grid(scene.workspace))
        points = grid.points
        cables = _cable_field(scene, points)  # computed at most once, only when a result is not kept
        results = {}
        for c in CONDITIONS:
            keep = partial(self._keep, self._kept[c.name])
            results[c.name] = c.check_kept(scene, grid_key, points, cables, keep)
            watch.lap(c.stage)
        return _on_grid(scene, grid, PointFeasibility(points, results), watch.timings)
