"""Admissible proposals: layouts that meet the geometric constraints before they are evaluated.

A search draws a design vector; one that breaks floor, keep-out or clearance is handed over as
drawn (the run loop journals it as `rejected:<constraint>`: never evaluated, never counted),
followed by its repair: by bisection on the segment from an admissible anchor (the search's
centre, or the best layout) towards it, which lands on the boundary of the admissible region
where an active constraint holds the optimum; or, without an anchor, by drawing again only the
axes of an obstacle that breaks a constraint (the rest of the draw is kept). A repair's steps
are checked here and not handed over. So a generation's evaluations go to admissible layouts,
at most one rejected layout beside each.
"""

from collections import Counter
from typing import Callable

import numpy as np

from ..constraints import first_violation
from ..errors import NoAdmissibleLayout

DRAWS_PER_PROPOSAL = 30  # broken draws a generation may spend per admissible proposal ...
FIRST_DRAWS = 30  # ... but it gives up after this many (each with its repair tried) if not one was admissible
REPAIR_STEPS = 6  # bisection steps: the repaired point is within 2^-6 of the segment's boundary
REDRAWS = 40  # draws of one obstacle's axes in a repair without an anchor


def bisect_towards(values: np.ndarray, anchor: np.ndarray, violation: Callable) -> np.ndarray | None:
    """The admissible point farthest from `anchor` towards `values` found by bisection, or None."""
    low, high = 0.0, 1.0
    for _ in range(REPAIR_STEPS):
        middle = (low + high) / 2
        if violation(anchor + middle * (values - anchor)) is None:
            low = middle
        else:
            high = middle
    return anchor + low * (values - anchor) if low > 0 else None


def obstacle_axes(space, name: str) -> list[int]:
    """Indices of the design axes that move obstacle `name`."""
    return [k for k, a in enumerate(space.axes) if a.group == "obstacles" and a.target == name]


def redraw_obstacles(values: np.ndarray, optimiser, rng: np.random.Generator, names=None) -> np.ndarray | None:
    """`values` with the axes of breaking obstacles (among `names`, default all movable ones)
    drawn again (uniformly) until admissible, or None."""
    space = optimiser.space
    blocks = {name: obstacle_axes(space, name) for name in (names or space.movable_obstacles)}
    values = np.array(values, float)
    for _ in range(REDRAWS):
        layout = space.layout(values)
        breaking = [n for n, axes in blocks.items() if axes and first_violation(layout, [n], optimiser.constraints) is not None]
        if not breaking:
            return values if optimiser.violation(values) is None else None
        axes = blocks[breaking[int(rng.integers(len(breaking)))]]
        values[axes] = space.from_unit(rng.random(len(space.axes)))[axes]
    return None


def admissible_proposals(draw: Callable, count: int, optimiser, anchors=(), rng: np.random.Generator | None = None, redraw=None) -> list:
    """`count` admissible vectors from `draw()` (fewer if the draws run out), each broken draw
    followed by its repair: towards the first admissible of `anchors`, else (given `rng`) by
    drawing breaking obstacles (among `redraw`, default all) again. Raises `NoAdmissibleLayout` when not one draw of the
    generation could be made admissible.
    """
    violation = optimiser.violation
    anchor = next((a for a in anchors if a is not None and violation(a) is None), None)
    proposals, accepted, broken = [], 0, Counter()
    while accepted < count and sum(broken.values()) < (DRAWS_PER_PROPOSAL * count if accepted else min(FIRST_DRAWS, DRAWS_PER_PROPOSAL * count)):
        values = draw()
        proposals.append(values)
        found = violation(values)
        if found is None:
            accepted += 1
            continue
        broken[found.constraint] += 1
        if anchor is not None:
            repaired = bisect_towards(values, anchor, violation)
        else:
            repaired = redraw_obstacles(values, optimiser, rng, redraw) if rng is not None else None
        if repaired is not None:
            proposals.append(repaired)
            accepted += 1
    if not accepted:
        counts = ", ".join(f"{name} {n}" for name, n in broken.most_common())
        raise NoAdmissibleLayout(
            f"no admissible layout found: {len(proposals)} proposals within the search bounds all broke a constraint ({counts}); "
            "widen the search bounds or relax the constraints"
        )
    return proposals
