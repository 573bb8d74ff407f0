"""Exhaustive search: a full grid over the design space, the reference for small spaces."""

import itertools

import numpy as np

from .base import Optimiser, Told

GENERATION_SIZE = 8


def points_per_axis(budget: int, dimensions: int) -> int:
    """The finest grid whose n^d points fit in the budget (less the baseline), at least 2."""
    n = 2
    while (n + 1) ** dimensions <= budget - 1:
        n += 1
    return n


class Exhaustive(Optimiser):
    name = "exhaustive"
    generation_size = GENERATION_SIZE

    def __init__(self, space, seed: int, budget: int, constraints=None, points: int | None = None):
        super().__init__(space, seed, budget)
        n = points or points_per_axis(budget, len(space.axes))
        axes = [np.linspace(axis.low, axis.high, n) for axis in space.axes]
        self.grid = [np.array(p) for p in itertools.product(*axes)]

    def propose(self, generation: int, history: list[Told]) -> list[np.ndarray]:
        start = (generation - 1) * self.generation_size
        return self.grid[start : start + self.generation_size]
