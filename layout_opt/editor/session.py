"""The editor's state: the layout being edited, the probe point, and its evaluation, kept fresh.

An edit (an obstacle pose, a pulley position, the probe point) changes the state at once, under
a lock, so edits compose; the evaluation runs in one worker thread on the newest state only
(`Coalescer`): while a drag sends poses faster than they evaluate, the ones in between are
dropped and the last one is always evaluated and shown. An evaluation is the reusing
`mss.evaluate.Evaluator` over the grid, the journal's status of the layout when an experiment
is given (`layout_opt.constraints`, `layout_opt.objective`, `layout_opt.required_paths`), and
the probe (`mss.check_points`).

Latency is measured server-side, from the edit to the end of the `show` callback (the page's
scene and panel messages queued and flushed), for the state that was shown; the first drawing
(which builds the per-mesh structures, about a second) is not an edit and does not count.
"""

import statistics
import threading
import time
import traceback
from dataclasses import dataclass
from typing import Callable

import numpy as np

from mss import Evaluator, FeasibilityMaps, Scene, check_points

from ..constraints import first_violation
from ..design_space import DesignSpace
from ..objective import objective_volumes, required_points
from ..required_paths import path_verdict
from .probe import Probe, explain_row

LATENCY_WINDOW = 200  # updates the median is taken over


@dataclass(frozen=True)
class Status:
    """The layout as the journal would judge it: `ok`, `rejected:<constraint>`, `infeasible:required_feasible`
    or `infeasible:required_path`."""

    name: str
    violation: float  # m for a rejected layout, failing required points for an infeasible one
    required: np.ndarray  # (K, 3) the required_feasible points in this layout [m]
    required_ok: np.ndarray  # (K,) bool
    outside_bounds: tuple[str, ...]  # design axes (`<name>.<axis>`) outside the search bounds
    detail: str = ""  # for a required path: its file and the move that fails


@dataclass(frozen=True)
class Update:
    """One evaluated state: what the page shows."""

    scene: Scene
    probe_point: np.ndarray  # (3,) D [m]
    maps: FeasibilityMaps
    volumes: dict  # the journal's volumes [m^3] (feasible_m3 inside the objective's region, W_c, W_f)
    status: Status | None  # None without an experiment
    probe: Probe
    requested_at: float  # perf_counter of the edit this state comes from


class Coalescer:
    """Runs `work(item, requested_at)` in a worker thread for the newest submitted item.

    Items submitted while one is being worked on replace each other; the newest is worked on
    next, so the last submitted item is always the last one worked on.
    """

    def __init__(self, work: Callable[[object, float], None]):
        self._work = work
        self._condition = threading.Condition()
        self._pending = None  # (item, requested_at) or None
        self._busy = False
        self._closed = False
        self.dropped = 0  # items replaced before they were worked on
        self._thread = threading.Thread(target=self._loop, name="editor-evaluation", daemon=True)
        self._thread.start()

    def submit(self, item) -> None:
        with self._condition:
            self.dropped += self._pending is not None
            self._pending = (item, time.perf_counter())
            self._condition.notify_all()

    def wait_idle(self, timeout: float = 30.0) -> bool:
        """Block until every submitted item has been worked on; False on timeout."""
        with self._condition:
            return self._condition.wait_for(lambda: self._pending is None and not self._busy, timeout)

    def close(self) -> None:
        with self._condition:
            self._closed = True
            self._condition.notify_all()
        self._thread.join(timeout=10)

    def _loop(self) -> None:
        while True:
            with self._condition:
                self._condition.wait_for(lambda: self._pending is not None or self._closed)
                if self._closed:
                    return
                (item, requested_at), self._pending, self._busy = self._pending, None, True
            try:
                self._work(item, requested_at)
            finally:
                with self._condition:
                    self._busy = False
                    self._condition.notify_all()


class EditorSession:
    """The edited layout and its evaluation; `show(update)` is called with each evaluated state,
    then `measured()` once an edit's latency is in `latencies`.

    `experiment` (a `layout_opt.experiment.Experiment`, optional) gives the search bounds, the
    constraints and the objective's region; its design space is built over `scene`.
    """

    def __init__(self, scene: Scene, experiment=None, show: Callable[[Update], None] | None = None,
                 measured: Callable[[], None] | None = None):
        self.original = scene
        self.experiment = experiment
        self.space = DesignSpace.from_experiment(experiment, scene) if experiment is not None else None
        self.evaluator = Evaluator()
        self.show = show or (lambda update: None)
        self.measured = measured or (lambda: None)
        self._lock = threading.Lock()
        self._scene = scene
        self._probe_point = _centre(scene)
        self.latencies: list[float] = []  # [s], of the states shown, newest last
        self.last: Update | None = None
        self.errors: list[BaseException] = []
        self._coalescer = Coalescer(self._evaluate_and_show)

    # --- edits --------------------------------------------------------------------------------

    @property
    def scene(self) -> Scene:
        with self._lock:
            return self._scene

    @property
    def probe_point(self) -> np.ndarray:
        with self._lock:
            return self._probe_point.copy()

    def move_obstacle(self, name: str, **pose) -> None:
        """Set some of obstacle `name`'s x, y, z [m] and yaw [rad], keeping the rest (and roll, pitch)."""
        with self._lock:
            current = self._scene.obstacle(name).pose
            xyz = [pose.get(axis, value) for axis, value in zip("xyz", current.xyz)]
            rpy = (current.rpy[0], current.rpy[1], pose.get("yaw", current.rpy[2]))
            self._scene = self._scene.with_obstacle_pose(name, xyz, rpy)
        self.refresh()

    def move_pulley(self, name: str, **position) -> None:
        """Set some of pulley `name`'s x, y, z [m]."""
        with self._lock:
            current = next(p.position for p in self._scene.mss.pulleys if p.name == name)
            self._scene = self._scene.with_pulley_position(name, [position.get(a, v) for a, v in zip("xyz", current)])
        self.refresh()

    def set_probe(self, point) -> None:
        with self._lock:
            self._probe_point = np.asarray(point, float).reshape(3).copy()
        self.refresh()

    def refresh(self, change: bool = True) -> None:
        """Evaluate the current state (coalesced with other pending requests).

        `change`: an edit, whose latency counts (the first drawing of the page is not one).
        """
        with self._lock:
            state = (self._scene, self._probe_point.copy(), change)
        self._coalescer.submit(state)

    def wait_idle(self, timeout: float = 30.0) -> Update:
        """Block until the newest state has been evaluated and shown; return it."""
        if not self._coalescer.wait_idle(timeout):
            raise TimeoutError(f"the editor did not finish evaluating within {timeout} s")
        if self.errors:
            raise self.errors[-1]
        return self.last

    def close(self) -> None:
        self._coalescer.close()

    @property
    def median_latency(self) -> float | None:
        """[s] median from an edit to its state shown, over the last LATENCY_WINDOW updates."""
        window = self.latencies[-LATENCY_WINDOW:]
        return statistics.median(window) if window else None

    @property
    def coalesced(self) -> int:
        """Edits dropped because a newer one arrived before they were evaluated."""
        return self._coalescer.dropped

    # --- evaluation ---------------------------------------------------------------------------

    def evaluate(self, scene: Scene, probe_point, requested_at: float | None = None) -> Update:
        """The evaluated state of `scene` with the probe at `probe_point` (no drawing)."""
        maps = self.evaluator.evaluate(scene)
        region = self.experiment.objective.region if self.experiment is not None else None
        required = self._required(scene)
        checked = check_points(scene, np.vstack([np.reshape(probe_point, (1, 3)), required]))  # one call: probe and required
        return Update(
            scene=scene,
            probe_point=np.asarray(probe_point, float),
            maps=maps,
            volumes=objective_volumes(maps, region),
            status=self.status(scene, checked.feasible[1:]) if self.experiment is not None else None,
            probe=explain_row(scene, checked, 0),
            requested_at=time.perf_counter() if requested_at is None else requested_at,
        )

    def _required(self, scene: Scene) -> np.ndarray:
        if self.experiment is None:
            return np.zeros((0, 3))
        return required_points(scene, self.experiment.constraints.required_feasible)

    def status(self, scene: Scene, required_ok: np.ndarray | None = None) -> Status:
        """The journal's verdict on `scene` (constraints first, as `optimise` checks them).

        `required_ok`: the feasibility of the required points, if already checked.
        """
        constraints = self.experiment.constraints
        required = self._required(scene)
        if required_ok is None:
            required_ok = check_points(scene, required).feasible
        values = self.space.values_of(scene)
        outside = tuple(
            axis.name for axis, value in zip(self.space.axes, values) if not axis.low - 1e-9 <= value <= axis.high + 1e-9
        )
        violation = first_violation(scene, self.space.movable_obstacles, constraints)
        if violation is not None:
            return Status(f"rejected:{violation.constraint}", violation.amount, required, required_ok, outside)
        failing = int((~required_ok).sum())
        if failing:
            return Status("infeasible:required_feasible", float(failing), required, required_ok, outside)
        for requirement in self.experiment.paths:  # in the order `objective.assess` checks them
            verdict = path_verdict(scene, requirement)
            if verdict is not None:
                return Status("infeasible:required_path", verdict.violation, required, required_ok, outside, verdict.detail)
        return Status("ok", 0.0, required, required_ok, outside)

    def _evaluate_and_show(self, state, requested_at: float) -> None:
        scene, probe_point, change = state
        try:
            update = self.evaluate(scene, probe_point, requested_at)
            self.show(update)
        except Exception as error:  # a bug: shown on stderr and kept for `wait_idle`; the editor keeps running
            traceback.print_exc()
            self.errors.append(error)
            return
        self.last = update
        if change:
            self.latencies.append(time.perf_counter() - requested_at)
            self.measured()


def _centre(scene: Scene) -> np.ndarray:
    """The first probe point: the middle of the workspace box [m]."""
    return (np.asarray(scene.workspace.min) + np.asarray(scene.workspace.max)) / 2
