"""The objective of a layout: the feasible volume [m^3], once its required points and paths are feasible.

`assess` is what a worker runs for one candidate: the experiment's `required_feasible` points
first (a handful of points, so a layout that fails them costs little), then its `required_paths`
(each checked continuously, every candidate: the journal's status of each is proven), then the
whole grid by the fast path, through an `mss.evaluate.Evaluator` that reuses what did not change.
"""

import time
from typing import NamedTuple

import numpy as np

from mss import Evaluator, Scene, check_points, reported, transform_points

from .experiment import AttachedPoint
from .map_view import MapView
from .required_paths import path_verdict


class Assessment(NamedTuple):
    status: str  # "ok", "infeasible:required_feasible" or "infeasible:required_path"
    violation: float  # required points that are not feasible, or see `required_paths.PathVerdict`
    volumes: dict  # `objective_volumes` (ok only)
    duration_s: float
    detail: str = ""  # what failed, in words (the path file and move)
    view: MapView | None = None  # the maps of the evaluation, for the recording (ok only)


def required_points(layout: Scene, required) -> np.ndarray:
    """(K, 3) lab-frame D positions of the `required_feasible` entries in `layout`."""
    points = []
    for entry in required:
        if isinstance(entry, AttachedPoint):
            points.append(transform_points(layout.obstacle(entry.obstacle).transform, [entry.offset])[0])
        else:
            points.append(np.asarray(entry, float))
    return np.array(points).reshape(-1, 3)


def region_mask(points: np.ndarray, region) -> np.ndarray:
    """Grid points inside the objective's region box (all of them without one)."""
    if region is None:
        return np.ones(len(points), bool)
    return ((points >= np.asarray(region.min)) & (points <= np.asarray(region.max))).all(axis=1)


def objective_volumes(maps, region) -> dict:
    """The journal's volumes [m^3] of an evaluation (`mss.conditions.volume_keys`): feasible
    inside `region` (or everywhere), then each condition's infeasible set. `maps`: the
    `FeasibilityMaps` or its `MapView`."""
    volumes = maps.volumes
    return {
        "feasible_m3": maps.grid.volume(maps.feasible & region_mask(maps.points, region)),
        **{f"{c.set_name}_m3": volumes[c.set_name] for c in reported()},
    }


def assess(layout: Scene, experiment, evaluator: Evaluator) -> Assessment:
    """Evaluate one layout that met the geometric constraints."""
    start = time.perf_counter()
    points = required_points(layout, experiment.constraints.required_feasible)
    if len(points):
        failing = int((~check_points(layout, points).feasible).sum())
        if failing:
            return Assessment("infeasible:required_feasible", float(failing), {}, time.perf_counter() - start)
    for requirement in experiment.paths:
        verdict = path_verdict(layout, requirement)
        if verdict is not None:
            return Assessment("infeasible:required_path", verdict.violation, {}, time.perf_counter() - start, verdict.detail)
    view = MapView.of(evaluator.evaluate(layout))
    return Assessment("ok", 0.0, objective_volumes(view, experiment.objective.region), time.perf_counter() - start, view=view)
