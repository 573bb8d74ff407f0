"""The compact maps a worker returns (`MapView`) against the evaluation they come from, and the
recording drawn from them without evaluating again."""

import copy

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from layout_opt.cli import main
from layout_opt.colours import NO_DISTRIBUTION_COLOUR, OVERLOAD_COLOUR, SLACK_COLOUR, map_colours, obstacle_colour
from layout_opt.run_dir import open_run
from layout_opt.map_view import MapView
from mss.conditions import reported
from mss.evaluate import Evaluator, evaluate
from mss.scene import load_scene
from tests.layout_opt.conftest import MOVING_EXPERIMENT, write_experiment


def test_the_view_holds_what_the_maps_show(scene_file):
    maps = evaluate(load_scene(scene_file))
    view = MapView.of(maps)
    assert np.array_equal(view.feasible, maps.feasible) and np.array_equal(view.points, maps.points)
    for condition in reported():
        failing = ~maps.ok(condition.name)
        assert np.array_equal(view.failing(condition.name), failing)
        attribution = condition.attribution(maps.results[condition.name])
        assert np.array_equal(view.attribution(condition.name)[failing], attribution[failing])
        assert (view.attribution(condition.name)[~failing] == -1).all()
    assert view.volumes == {c.set_name: maps.volumes[c.set_name] for c in reported()}
    per_obstacle = view.failing_by_obstacle("collision")  # drawn per obstacle: where each one blocks
    assert list(per_obstacle) == list(maps.obstacle_names)
    for column, mask in zip(maps.results["collision"].blocked.T, per_obstacle.values()):
        assert np.array_equal(mask, column)
    assert np.array_equal(np.any(list(per_obstacle.values()), axis=0), view.failing("collision"))
    assert view.failing_by_obstacle("force") is None


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_a_map_vertex_has_the_colour_of_its_grid_points_cause(module_scene_file, seed):
    """A vertex within half a grid spacing of a failing point: that point's cause, by the legend
    (collision: the blocking obstacle's colour; force: blue f_min, red f_max; grey: none)."""
    view = _view(module_scene_file)
    rng = np.random.default_rng(seed)
    for condition in reported():
        failing = np.flatnonzero(view.failing(condition.name))
        chosen = rng.choice(failing, 5)
        vertices = view.points[chosen] + rng.uniform(-0.45, 0.45, (5, 3)) * view.grid.spacing
        causes = view.attribution(condition.name)[chosen]
        legend = ([obstacle_colour(j) for j in range(len(view.obstacle_names))] if condition.name == "collision"
                  else [SLACK_COLOUR, OVERLOAD_COLOUR])
        expected = [legend[c] if c >= 0 else NO_DISTRIBUTION_COLOUR for c in causes]
        assert [tuple(c[:3]) for c in map_colours(view, condition.name, vertices)] == expected


_VIEWS = {}


def _view(scene_file) -> MapView:
    if scene_file not in _VIEWS:
        _VIEWS[scene_file] = MapView.of(evaluate(load_scene(scene_file)))
    return _VIEWS[scene_file]


def test_the_driver_evaluates_each_candidate_once(tmp_path, monkeypatch):
    """With one worker (this process) and the recording on: one grid evaluation per evaluated
    candidate, the recording's volumes still the journal's."""
    calls = []
    original = Evaluator.evaluate
    monkeypatch.setattr(Evaluator, "evaluate", lambda self, layout: calls.append(1) or original(self, layout))
    experiment = write_experiment(tmp_path, copy.deepcopy(MOVING_EXPERIMENT))
    assert main(["optimise", str(experiment), "--out", str(tmp_path / "run"), "--budget", "4"]) == 0
    view = open_run(tmp_path / "run")
    evaluated = [c for c in view.candidates if c.evaluated]
    assert len(calls) == len(evaluated) == 4
