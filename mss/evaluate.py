"""One layout's feasibility over the workspace grid: the paper's simulator as one call.

`evaluate(scene)` computes masks and margins for every grid position of D (fast path by
default, or the per-point reference); meshes are made on demand by `mss.maps`. `check_points`
does the same for any positions. `Evaluator` serves a layout search: it keeps the tension field
while the pulleys stay, and each obstacle's collision column while that obstacle stays.
"""

import time
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Callable, Literal

import numpy as np

from .collision import CollisionResult, PointSet, collisions, collisions_reference, combine_columns, obstacle_collisions
from .collision.culling import point_blocks
from .grid import WorkspaceGrid, workspace_grid
from .kinematics import cables as cable_vectors, kinematic_ok
from .scene import Scene
from .tension import TensionResult, tension_margin, tension_margin_reference

Method = Literal["fast", "reference"]
METHODS = ("fast", "reference")
MARGIN_TOLERANCE = 1e-9  # N: round-off of an exactly balanced distribution still counts as feasible
Progress = Callable[[str, int, int], None]


@dataclass(frozen=True)
class PointFeasibility:
    """Masks (N,) at N positions of D, with the tension margin and the attribution of causes."""

    points: np.ndarray  # (N, 3) D positions [m]
    kinematic_ok: np.ndarray
    tension: TensionResult  # margin [N], limiting cable and bound
    collision: CollisionResult  # blocked (N, n_obstacles), blocking part and obstacle

    @property
    def force_feasible(self) -> np.ndarray:
        return self.tension.margin >= -MARGIN_TOLERANCE

    @property
    def collision_free(self) -> np.ndarray:
        return self.collision.collision_free

    @property
    def feasible(self) -> np.ndarray:
        return self.collision_free & self.force_feasible & self.kinematic_ok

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
        """The set of each volume key, as a mask (N,)."""
        return {
            "workspace": np.ones(len(self.points), bool),
            "collision_infeasible": ~self.collision_free,
            "force_infeasible": ~self.force_feasible,
            "infeasible": ~self.feasible,
            "feasible": self.feasible,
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
        return {
            "points": self.points,
            "collision_free": self.collision_free,
            "force_feasible": self.force_feasible,
            "kinematic_ok": self.kinematic_ok,
            "feasible": self.feasible,
            "tension_margin": self.tension.margin,
            "limiting_cable": self.tension.limiting_cable,
            "limiting_bound": self.tension.limiting_bound,
            "blocked": self.collision.blocked,
            "blocking_part": self.collision.blocking_part,
            "blocking_obstacle": self.collision.blocking_obstacle,
            "obstacle_names": np.array(self.obstacle_names, dtype=str),
            "pulley_names": np.array(self.pulley_names, dtype=str),
        }


class _Stopwatch:
    def __init__(self):
        self.timings, self._clock = {}, time.perf_counter()

    def lap(self, stage: str) -> None:
        now = time.perf_counter()
        self.timings[stage] = self.timings.get(stage, 0.0) + now - self._clock
        self._clock = now


def check_points(scene: Scene, points, method: Method = "fast", progress: Progress | None = None, _watch=None) -> PointFeasibility:
    """Feasibility of the MSS of `scene` with D at each of `points` (N, 3) [m].

    `method`: "fast" (vectorised) or "reference" (the paper's per-point FCL and LP; slow).
    `progress(stage, done, total)` is called during the reference method's per-point loops.
    """
    if method not in METHODS:
        raise ValueError(f"unknown method '{method}'; choose one of: {', '.join(METHODS)}")
    watch = _watch or _Stopwatch()
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    mss = scene.mss
    cables = cable_vectors(mss.pulley_positions, points)
    reachable = kinematic_ok(cables.lengths, mss.cable_length_limits)
    watch.lap("kinematics")
    n = len(points)
    report = {stage: (lambda done, s=stage: progress(s, done, n)) if progress else None for stage in ("tension", "collision")}
    if method == "fast":
        tension = tension_margin(cables.directions, mss.tension_limits, mss.suspension_force_range)
    else:
        tension = tension_margin_reference(cables.directions, mss.tension_limits, mss.suspension_force_range, report["tension"])
    watch.lap("tension")
    collision = collisions(scene, points) if method == "fast" else collisions_reference(scene, points, report["collision"])
    watch.lap("collision")
    return PointFeasibility(points, reachable, tension, collision)


def evaluate(scene: Scene, method: Method = "fast", progress: Progress | None = None) -> FeasibilityMaps:
    """Feasibility of every grid position of D in `scene` (see `check_points`)."""
    watch = _Stopwatch()
    grid = workspace_grid(scene.workspace)
    watch.lap("grid")
    result = check_points(scene, grid.points, method, progress, watch)
    return _on_grid(scene, grid, result, watch.timings)


def _on_grid(scene: Scene, grid: WorkspaceGrid, result: PointFeasibility, timings: dict) -> FeasibilityMaps:
    return FeasibilityMaps(
        points=result.points,
        kinematic_ok=result.kinematic_ok,
        tension=result.tension,
        collision=result.collision,
        grid=grid,
        obstacle_names=tuple(o.name for o in scene.obstacles),
        pulley_names=tuple(p.name for p in scene.mss.pulleys),
        timings=timings,
    )


class Evaluator:
    """Fast-path evaluation of many layouts on one grid, reusing what did not change.

    The tension field depends on the pulleys, limits and force only; the reachable mask on the
    pulleys and cable length limits; an obstacle's collision column on that obstacle and the MSS
    geometry only. All are kept (least recently used first out, `capacity` entries each; columns
    as int8) and the result equals a fresh `evaluate`.
    """

    def __init__(self, capacity: int = 64):
        self.capacity = capacity
        self._reachable: OrderedDict = OrderedDict()
        self._tension: OrderedDict = OrderedDict()
        self._columns: OrderedDict = OrderedDict()
        self._blocks: OrderedDict = OrderedDict()  # the grid's culling blocks, per grid
        self.hits = {"kinematics": 0, "tension": 0, "obstacle": 0}

    def _cached(self, cache: OrderedDict, key, compute, counter: str | None = None):
        if key in cache:
            cache.move_to_end(key)
            if counter is not None:
                self.hits[counter] += 1
            return cache[key]
        value = compute()
        cache[key] = value
        if len(cache) > self.capacity:
            cache.popitem(last=False)
        return value

    def evaluate(self, scene: Scene) -> FeasibilityMaps:
        watch = _Stopwatch()
        grid = workspace_grid(scene.workspace)
        points = grid.points
        mss = scene.mss
        grid_key = (scene.workspace.min, scene.workspace.max, scene.workspace.spacing)
        pulleys = tuple(p.position for p in mss.pulleys)
        cables = []  # computed at most once per call, only when a field below is not cached

        def cable_field():
            if not cables:
                cables.append(cable_vectors(mss.pulley_positions, points))
            return cables[0]

        reachable = self._cached(
            self._reachable, (grid_key, pulleys, mss.cable_length_limits),
            lambda: kinematic_ok(cable_field().lengths, mss.cable_length_limits), "kinematics",
        )
        watch.lap("kinematics")
        tension_key = (grid_key, pulleys, mss.tension_limits, mss.suspension_force_range)
        tension = self._cached(
            self._tension, tension_key,
            lambda: tension_margin(cable_field().directions, mss.tension_limits, mss.suspension_force_range), "tension",
        )
        watch.lap("tension")
        geometry = (mss.cable_diameter, mss.platform_diameter, mss.coupling_offset, mss.coupling_diameter)
        mss_key = (grid_key, pulleys, geometry)
        blocks = self._cached(self._blocks, grid_key, lambda: point_blocks(np.ascontiguousarray(points.T)))
        point_set = PointSet(points, mss, blocks)
        columns = [
            self._cached(self._columns, (mss_key, obstacle), lambda o=obstacle: _compact(obstacle_collisions(o, mss, point_set)), "obstacle")
            for obstacle in scene.obstacles
        ]
        collision = combine_columns(columns, len(points))
        watch.lap("collision")
        return _on_grid(scene, grid, PointFeasibility(points, reachable, tension, collision), watch.timings)


def _compact(column: np.ndarray) -> np.ndarray:
    """A collision column (part indices, -1 free) as int8 when the parts fit (what the cache holds)."""
    return column.astype(np.int8) if column.max(initial=-1) < 127 else column
