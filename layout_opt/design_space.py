"""The design space: a design vector of the moving axes <-> a `Scene` layout.

An axis is one coordinate of one obstacle pose (x, y, z [m], roll, pitch, yaw [rad]) or one
pulley position (x, y, z [m]), named `<name>.<axis>` (e.g. `mockup_satellite.x`, `p1.z`), with
absolute bounds in the lab frame. An axis given a bare number in the experiment is fixed at
it for every candidate; an axis not named keeps its scene value. The baseline is the scene
unchanged (fixed axes included), so its vector may lie outside the bounds.
"""

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from mss import Scene

OBSTACLE_AXES = ("x", "y", "z", "roll", "pitch", "yaw")
NEAR_BOUND_SHARE = 0.01  # a value this close to a bound (share of the axis's range) is flagged
FULL_TURN = 2 * np.pi - 1e-3  # rad: an angle axis this wide has no bound in effect


class NearBound(NamedTuple):
    """A design value at (within `NEAR_BOUND_SHARE` of) a bound of its search range."""

    axis: "Axis"
    value: float
    side: str  # "lower" or "upper"

    @property
    def words(self) -> str:
        unit = "rad" if self.axis.axis in ("roll", "pitch", "yaw") else "m"
        bound = self.axis.low if self.side == "lower" else self.axis.high
        return (f"{self.axis.name} = {self.value:.4f} {unit} is within {NEAR_BOUND_SHARE:.0%} of its {self.side} search bound "
                f"{bound:g} {unit} (range [{self.axis.low:g}, {self.axis.high:g}]): the best layout may lie beyond it; "
                "widen that bound in the experiment")


@dataclass(frozen=True)
class Axis:
    group: str  # "obstacles" or "pulleys"
    target: str  # obstacle or pulley name
    axis: str  # x, y, z, roll, pitch, yaw
    low: float
    high: float

    @property
    def name(self) -> str:
        return f"{self.target}.{self.axis}"


@dataclass(frozen=True)
class DesignSpace:
    scene: Scene  # the baseline layout
    axes: tuple[Axis, ...]  # the moving axes, in experiment order
    fixed: tuple[tuple[str, str, str, float], ...]  # (group, target, axis, value) set on every candidate

    @classmethod
    def from_experiment(cls, experiment, scene: Scene) -> "DesignSpace":
        """The space of an `experiment.Experiment` over its scene."""
        axes, fixed = [], []
        for group in ("obstacles", "pulleys"):
            for target, bounds in getattr(experiment.search, group).items():
                for axis, bound in bounds.model_dump(exclude_none=True).items():
                    if isinstance(bound, (list, tuple)) and bound[0] < bound[1]:
                        axes.append(Axis(group, target, axis, float(bound[0]), float(bound[1])))
                    else:
                        value = bound[0] if isinstance(bound, (list, tuple)) else bound
                        fixed.append((group, target, axis, float(value)))
        return cls(scene, tuple(axes), tuple(fixed))

    @property
    def names(self) -> list[str]:
        return [axis.name for axis in self.axes]

    @property
    def low(self) -> np.ndarray:
        return np.array([axis.low for axis in self.axes])

    @property
    def high(self) -> np.ndarray:
        return np.array([axis.high for axis in self.axes])

    @property
    def movable_obstacles(self) -> list[str]:
        names = {axis.target for axis in self.axes if axis.group == "obstacles"}
        names |= {target for group, target, _, _ in self.fixed if group == "obstacles"}
        return [o.name for o in self.scene.obstacles if o.name in names]

    def values_of(self, scene: Scene) -> np.ndarray:
        """The design vector of the moving axes as they are in `scene`."""
        return np.array([_read(scene, axis.group, axis.target, axis.axis) for axis in self.axes])

    @property
    def baseline(self) -> np.ndarray:
        return self.values_of(self.scene)

    def layout(self, values, baseline: bool = False) -> Scene:
        """The scene with the fixed axes set and the moving axes at `values`.

        `baseline`: the unchanged scene, fixed axes not applied (candidate 0).
        """
        if baseline:
            return self.scene
        settings = [(g, t, a, v) for g, t, a, v in self.fixed]
        settings += [(axis.group, axis.target, axis.axis, float(v)) for axis, v in zip(self.axes, values)]
        scene = self.scene
        for group, target, axis, value in settings:
            scene = _write(scene, group, target, axis, value)
        return scene

    def position_bounds(self, thickness: float) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Target name -> (min, max) [m] of the box its position (pulley, obstacle origin) may move in.

        Targets with a moving x, y or z only; along an axis that does not move the box spans
        `thickness` [m] around the axis's value (fixed axes applied).
        """
        start = self.layout(self.baseline)
        bounds = {}
        for axis in self.axes:
            if axis.axis not in ("x", "y", "z"):
                continue
            if axis.target not in bounds:
                centre = np.array([_read(start, axis.group, axis.target, a) for a in "xyz"])
                bounds[axis.target] = (centre - thickness / 2, centre + thickness / 2)
            low, high = bounds[axis.target]
            k = "xyz".index(axis.axis)
            low[k], high[k] = axis.low, axis.high
        return bounds

    def near_bounds(self, values) -> list[NearBound]:
        """The moving axes whose value in `values` lies within `NEAR_BOUND_SHARE` of the axis's
        range from a bound, inside the range (an angle axis spanning a full turn has no bound)."""
        found = []
        for axis, value in zip(self.axes, np.asarray(values, float)):
            width = axis.high - axis.low
            if axis.axis in ("roll", "pitch", "yaw") and width >= FULL_TURN:
                continue
            if axis.low <= value <= axis.low + NEAR_BOUND_SHARE * width:
                found.append(NearBound(axis, float(value), "lower"))
            elif axis.high - NEAR_BOUND_SHARE * width <= value <= axis.high:
                found.append(NearBound(axis, float(value), "upper"))
        return found

    def to_unit(self, values) -> np.ndarray:
        return (np.asarray(values, float) - self.low) / (self.high - self.low)

    def from_unit(self, unit) -> np.ndarray:
        """The design vector of unit-cube coordinates; [0, 1] maps into the bounds exactly (no rounding past them)."""
        return np.clip(self.low + np.asarray(unit, float) * (self.high - self.low), self.low, self.high)


def _read(scene: Scene, group: str, target: str, axis: str) -> float:
    if group == "pulleys":
        position = next(p.position for p in scene.mss.pulleys if p.name == target)
        return float(position["xyz".index(axis)])
    pose = scene.obstacle(target).pose
    index = OBSTACLE_AXES.index(axis)
    return float((pose.xyz + pose.rpy)[index])


def _write(scene: Scene, group: str, target: str, axis: str, value: float) -> Scene:
    if group == "pulleys":
        position = list(next(p.position for p in scene.mss.pulleys if p.name == target))
        position["xyz".index(axis)] = value
        return scene.with_pulley_position(target, position)
    pose = scene.obstacle(target).pose
    coordinates = list(pose.xyz + pose.rpy)
    coordinates[OBSTACLE_AXES.index(axis)] = value
    return scene.with_obstacle_pose(target, coordinates[:3], coordinates[3:])
