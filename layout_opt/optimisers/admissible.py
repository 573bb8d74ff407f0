"""Admissible proposals: layouts that meet the geometric constraints before they are evaluated.

A search draws a design vector; one that breaks floor, keep-out or clearance is resampled, or
repaired by bisection on the segment from an admissible anchor (the search's centre or the best
layout) towards it, which lands on the boundary of the admissible region where an active
constraint holds the optimum. Every broken draw is handed over too, before its replacement, so
that the run loop journals it as `rejected:<constraint>`: never evaluated, never counted.
"""

from collections import Counter
from typing import Callable

import numpy as np

from ..errors import NoAdmissibleLayout

DRAWS_PER_PROPOSAL = 30  # broken draws a generation may spend per admissible proposal ...
FIRST_DRAWS = 300  # ... but it gives up after this many if not one was admissible
REPAIR_STEPS = 6  # bisection steps: the repaired point is within 2^-6 of the segment's boundary


def repair(values: np.ndarray, anchor: np.ndarray, violation: Callable) -> np.ndarray | None:
    """The admissible point farthest from `anchor` towards `values` found by bisection, or None."""
    low, high = 0.0, 1.0
    for _ in range(REPAIR_STEPS):
        middle = (low + high) / 2
        if violation(anchor + middle * (values - anchor)) is None:
            low = middle
        else:
            high = middle
    return anchor + low * (values - anchor) if low > 0 else None


def admissible_proposals(draw: Callable, count: int, violation: Callable, anchor: np.ndarray | None = None) -> tuple[list, list]:
    """`count` admissible vectors from `draw()` (fewer if the draws run out).

    Returns (proposals, admissible): every draw in order, each broken one followed by its
    repair when `anchor` is given and admissible; and the admissible ones alone. Raises
    `NoAdmissibleLayout` when not one draw of the generation could be made admissible.
    """
    if anchor is not None and violation(anchor) is not None:
        anchor = None
    proposals, accepted, broken = [], [], Counter()
    while len(accepted) < count and sum(broken.values()) < (DRAWS_PER_PROPOSAL * count if accepted else min(FIRST_DRAWS, DRAWS_PER_PROPOSAL * count)):
        values = draw()
        proposals.append(values)
        found = violation(values)
        if found is None:
            accepted.append(values)
            continue
        broken[found.constraint] += 1
        repaired = repair(values, anchor, violation) if anchor is not None else None
        if repaired is not None:
            proposals.append(repaired)
            accepted.append(repaired)
    if not accepted:
        counts = ", ".join(f"{name} {n}" for name, n in broken.most_common())
        raise NoAdmissibleLayout(
            f"no admissible layout found: {len(proposals)} proposals within the search bounds all broke a constraint ({counts}); "
            "widen the search bounds or relax the constraints"
        )
    return proposals, accepted
