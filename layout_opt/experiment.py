"""The experiment file: which obstacles and pulleys move and within what, the constraints, the
objective and the optimiser. Validated like a scene (pydantic, unknown keys refused) and refused
before anything is written.
"""

from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, PrivateAttr, model_validator

import numpy as np

from mss import LAB_SIZE, FileModel, InputFileError, Real, Scene, SceneError, load_scene, read_yaml_mapping, validate

from .design_space import DesignSpace
from .optimisers import METHODS
from .required_paths import PathRequirement, RequiredPath, load_required_paths

Bound = Real | tuple[Real, Real]  # a range [low, high], or a bare number that fixes the axis



class ExperimentError(InputFileError):
    """An experiment file is unusable: one line naming the file, the key and a fix."""


class _AxisBounds(FileModel):
    @model_validator(mode="after")
    def _not_reversed(self):
        for axis, bound in self.model_dump(exclude_none=True).items():
            if isinstance(bound, (list, tuple)) and bound[0] > bound[1]:
                raise ValueError(f"{axis}: bounds are reversed ({bound[0]} > {bound[1]}), write [low, high]")
        return self


class ObstacleBounds(_AxisBounds):
    """Absolute pose bounds of a movable obstacle, lab frame [m, rad]."""

    x: Bound | None = None
    y: Bound | None = None
    z: Bound | None = None
    roll: Bound | None = None
    pitch: Bound | None = None
    yaw: Bound | None = None


class PulleyBounds(_AxisBounds):
    """Absolute position bounds of a movable pulley [m]."""

    x: Bound | None = None
    y: Bound | None = None
    z: Bound | None = None


class Search(FileModel):
    obstacles: dict[str, ObstacleBounds] = {}
    pulleys: dict[str, PulleyBounds] = {}


class Box2(FileModel):
    min: tuple[Real, Real]
    max: tuple[Real, Real]

    @model_validator(mode="after")
    def _ordered(self):
        if any(low >= high for low, high in zip(self.min, self.max)):
            raise ValueError("min must be below max on both axes")
        return self


class Box3(FileModel):
    min: tuple[Real, Real, Real]
    max: tuple[Real, Real, Real]

    @model_validator(mode="after")
    def _ordered(self):
        if any(low >= high for low, high in zip(self.min, self.max)):
            raise ValueError("min must be below max on every axis")
        return self


class AttachedPoint(FileModel):
    """A D position fixed in a (movable) obstacle's frame [m]."""

    obstacle: str
    offset: tuple[Real, Real, Real]


class Constraints(FileModel):
    floor: Box2 | None = None
    clearance: Annotated[float, Field(strict=True, ge=0)] | None = None
    keep_out: list[Box3] = []
    required_feasible: list[tuple[Real, Real, Real] | AttachedPoint] = []
    required_paths: list[Path | RequiredPath] = []  # check-path CSV files, relative to the experiment file


class Objective(FileModel):
    kind: Literal["feasible_volume"] = "feasible_volume"
    region: Box3 | None = None
    trade_off: Literal["relocation"] | None = None  # also minimise the relocation effort: a Pareto front


class Optimiser(FileModel):
    method: Literal[METHODS] = "auto"  # with objective.trade_off, auto means motpe
    budget: Annotated[int, Field(strict=True, ge=1)] = 300
    seed: Annotated[int, Field(strict=True, ge=0)] = 0
    workers: Annotated[int, Field(strict=True, ge=1)] = 1


class Experiment(FileModel):
    scene: Path
    search: Search = Search()
    constraints: Constraints = Constraints()
    objective: Objective = Objective()
    optimiser: Optimiser = Optimiser()
    _paths: tuple[PathRequirement, ...] = PrivateAttr(default=())

    @property
    def paths(self) -> tuple[PathRequirement, ...]:
        """The required paths as loaded (D positions), in `constraints.required_paths` order."""
        return self._paths


def load_experiment(path, progress=None) -> tuple[Experiment, Scene]:
    """Read and validate an experiment file and the scene it names; raise `MssError` if bad.
    `progress(stage, done, total)` hears the load steps of large mesh files."""
    path = Path(path)
    raw = read_yaml_mapping(path, ExperimentError, "at least 'scene'")
    experiment = validate(Experiment, raw, path, ExperimentError)
    scene_path = (path.parent / experiment.scene).resolve()
    try:
        scene = load_scene(scene_path, progress=progress)
    except SceneError as error:
        raise ExperimentError(path, "scene", str(error)) from None
    experiment = experiment.model_copy(update={"scene": scene_path})
    check_against_scene(path, experiment, scene)
    check_sizes(path, experiment, scene)
    experiment._paths = load_required_paths(path, experiment.constraints.required_paths, scene, ExperimentError)
    if not DesignSpace.from_experiment(experiment, scene).axes:
        raise ExperimentError(path, "search", "no axis moves", "give at least one range [low, high] with low < high")
    return experiment, scene


def check_against_scene(path: Path, experiment: Experiment, scene: Scene) -> None:
    """Refuse (`ExperimentError` naming `path`) search or required-point names that `scene` lacks."""
    obstacles = [o.name for o in scene.obstacles]
    pulleys = [p.name for p in scene.mss.pulleys]
    for group, known, bounds in (("obstacles", obstacles, experiment.search.obstacles), ("pulleys", pulleys, experiment.search.pulleys)):
        unknown = [name for name in bounds if name not in known]
        if unknown:
            raise ExperimentError(path, f"search.{group}", f"unknown {group[:-1]} name(s): {', '.join(unknown)}", f"the scene has: {', '.join(known)}")
    for index, point in enumerate(experiment.constraints.required_feasible):
        if isinstance(point, AttachedPoint) and point.obstacle not in obstacles:
            raise ExperimentError(path, f"constraints.required_feasible[{index}].obstacle", f"unknown obstacle '{point.obstacle}'", f"the scene has: {', '.join(obstacles)}")


def check_sizes(path: Path, experiment: Experiment, scene: Scene) -> None:
    """Refuse bounds beyond any lab, a clearance wider than the workspace and a required point
    outside the workspace box (unit slips and typos that no search can satisfy)."""
    low, high = np.array(scene.workspace.min), np.array(scene.workspace.max)
    diagonal = float(np.linalg.norm(high - low))
    for group, bounds in (("obstacles", experiment.search.obstacles), ("pulleys", experiment.search.pulleys)):
        for name, axes in bounds.items():
            for axis, bound in axes.model_dump(exclude_none=True).items():
                if np.any(np.abs(bound) > LAB_SIZE):
                    raise ExperimentError(path, f"search.{group}.{name}.{axis}", f"{np.atleast_1d(bound).tolist()} is beyond any lab ({LAB_SIZE:g} m)",
                                          "give bounds in metres and radians")
    clearance = experiment.constraints.clearance
    if clearance is not None and clearance > diagonal:
        raise ExperimentError(path, "constraints.clearance", f"{clearance:g} m is larger than the workspace ({diagonal:.3g} m across)",
                              "give it in metres, e.g. 0.2")
    for index, point in enumerate(experiment.constraints.required_feasible):
        if not isinstance(point, AttachedPoint) and (np.any(np.array(point) < low) or np.any(np.array(point) > high)):
            raise ExperimentError(path, f"constraints.required_feasible[{index}]", f"{list(point)} is outside the workspace box "
                                  f"{list(scene.workspace.min)} to {list(scene.workspace.max)}", "give a D position inside the scene's workspace")
