"""A compass search on admissible layouts: the local polish that walks to the active constraints.

From a centre (the best layout), each generation moves every axis in turn by `step` up and
down (unit-cube coordinates, clipped into the bounds); a move that breaks a constraint is
handed over as drawn (journaled as rejected) and repaired by bisection back towards the centre
(`admissible.bisect_towards`), so it lands on the boundary of the admissible region. The first
step reaches the bounds, so one generation tries every axis pushed against a bound or against
the constraint in its way: where an optimum lies, in a corner of bounds and clearances. A
generation after which a better layout is known (found by it, or by another stage in between)
moves the centre there; one that does not halves the step. Below `MIN_STEP` the search restarts
from the best layout far from where earlier searches ended (a multi-start: another basin). No
randomness: proposals depend on the journal only.
"""

from typing import NamedTuple

import numpy as np

from .admissible import bisect_towards
from .base import Told, best_told

FIRST_STEP = 1.0  # unit cube: the first moves reach the bounds
MIN_STEP = 1 / 64  # a search ends below this step (2^-6 of an axis' range) ...
DISTINCT = 0.25  # ... and the next starts from the best layout this far (max-norm) from every end so far


class Centre(NamedTuple):
    values: np.ndarray
    unit: np.ndarray
    score: float


def _centre(space, candidate: Told) -> Centre:
    values = np.clip(candidate.values, space.low, space.high)  # the baseline may lie outside the bounds
    return Centre(values, np.clip(space.to_unit(values), 0.0, 1.0), candidate.score)


def _start(space, history: list[Told], ends: list[np.ndarray]) -> Centre:
    """The best evaluated layout at least `DISTINCT` from every earlier search's end (the best
    of all when every one is near an end: every basin seen has been searched)."""
    ranked = sorted((c for c in history if c.evaluated), key=lambda c: (c.score, c.id))
    for candidate in ranked:
        if all(np.abs(_centre(space, candidate).unit - end).max() >= DISTINCT for end in ends):
            return _centre(space, candidate)
    return _centre(space, ranked[0])


def propose_compass(optimiser, generation: int, generations: dict[int, list[Told]], history: list[Told]) -> list[np.ndarray]:
    """Proposals of `generation` for the compass searches whose earlier generations are `generations`.

    `generations`: generation number -> its finished candidates, for the compass's generations
    only; `history`: every finished candidate before `generation`.
    """
    space = optimiser.space
    before = lambda g: [c for c in history if c.generation < g]  # noqa: E731
    numbers = sorted(generations)
    ends: list[np.ndarray] = []
    centre, step = _start(space, before(numbers[0] if numbers else generation), ends), FIRST_STEP
    previous = numbers[0] - 1 if numbers else generation
    for number in numbers:
        found = best_told([c for c in history if previous < c.generation <= number])  # its moves, and what others found meanwhile
        previous = number
        if found is not None and found.score < centre.score:
            centre = _centre(space, found)
        else:
            step /= 2
        if step < MIN_STEP:
            ends.append(centre.unit)
            centre, step = _start(space, before(number + 1), ends), FIRST_STEP
    moves = []
    for axis in range(len(space.axes)):
        for sign in (1.0, -1.0):
            unit = centre.unit.copy()
            unit[axis] = np.clip(unit[axis] + sign * step, 0.0, 1.0)
            if unit[axis] != centre.unit[axis]:
                moved = centre.values.copy()
                moved[axis] = space.from_unit(unit)[axis]
                moves.append(moved)
    proposals = []
    for values in moves:
        proposals.append(values)
        if optimiser.violation(values) is not None:
            repaired = bisect_towards(values, centre.values, optimiser.violation)
            if repaired is not None:
                proposals.append(repaired)
    return proposals
