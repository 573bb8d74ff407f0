"""The floor plan: the move arrow joins the old and new pose origins (the move report.md gives),
required points are drawn, and a design value at a search bound is flagged."""

import numpy as np

from layout_opt.design_space import Axis, DesignSpace
from layout_opt.report import layout_moves
from layout_opt.floorplan import floorplan_figure
from mss.evaluate import evaluate
from mss.scene import load_scene


def test_arrow_runs_from_old_to_new_pose_origin_as_the_moves_say(scene_file):
    baseline = load_scene(scene_file)
    layout = baseline.with_obstacle_pose("block", [4.2, 1.9, 0.0], [0.0, 0.0, 1.3])  # turned: centroid != origin
    required = (np.array([[2.0, 2.0, 1.5], [4.0, 1.0, 1.0]]), np.array([True, False]))
    fig = floorplan_figure(baseline, layout, evaluate(layout), "test", required=required)
    ax = fig.axes[0]
    arrows = [t for t in ax.texts if getattr(t, "arrow_patch", None) is not None and t.arrow_patch.get_edgecolor()[:3] == (0, 0, 0)]
    assert len(arrows) == 1
    (move,) = layout_moves(baseline, layout)
    np.testing.assert_allclose(arrows[0].xyann, move["from"]["xyz"][:2])
    np.testing.assert_allclose(arrows[0].xy, move["to"]["xyz"][:2])
    assert move["words"].startswith("move block 1.20 m in +x and 0.60 m in -y")
    lines = {line.get_label(): line for line in ax.get_lines()}
    np.testing.assert_allclose(lines["required point, feasible"].get_xydata(), [[2.0, 2.0]])
    np.testing.assert_allclose(lines["required point, NOT feasible"].get_xydata(), [[4.0, 1.0]])
    np.testing.assert_allclose(lines["pose origin, old and new"].get_xydata(), [[3.0, 2.5], [4.2, 1.9]])


def test_values_within_one_percent_of_a_bound_are_flagged(scene_file):
    axes = (
        Axis("obstacles", "block", "x", 1.0, 4.5),
        Axis("obstacles", "block", "yaw", -np.pi, np.pi),  # a full turn: no bound in effect
        Axis("obstacles", "block", "roll", -0.2, 0.2),
        Axis("pulleys", "p1", "z", 3.3, 3.7),
    )
    space = DesignSpace(load_scene(scene_file), axes, ())
    near = space.near_bounds([1.0 + 0.034, np.pi, 0.1979, 3.5])
    assert [(n.axis.name, n.side) for n in near] == [("block.x", "lower"), ("block.roll", "upper")]
    assert near[0].words.startswith("block.x = 1.0340 m is within 1% of its lower search bound 1 m (range [1, 4.5])")
    assert space.near_bounds([1.0 + 0.036, 0.0, 0.0, 3.3 - 1e-9]) == []  # outside the range: not a search result
