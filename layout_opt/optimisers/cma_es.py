"""CMA-ES (the `cmaes` package, as Optuna's CmaEsSampler uses it) through ask/tell.

The search runs in the unit cube of the design space, from the baseline layout (clipped into the
bounds). Its state is rebuilt from the journal at every generation by telling it each finished
generation's stored solutions and scores, and its random numbers for generation g come from
(seed, g): proposals depend on the seed and the journal only. Constraints: a broken one scores a
penalty that grows with the violation, so the search is pushed back into the feasible region.
A generation cut short (the budget or the proposal cap ended it; a resumed run with a larger
budget goes on from there) is not told: CMA-ES learns from whole generations only.
"""

import numpy as np
from cmaes import CMA

from .base import Optimiser, Told, generation_seed

INITIAL_SIGMA = 0.3  # in unit-cube coordinates


class CmaEs(Optimiser):
    name = "cmaes"

    def __init__(self, space, seed: int, budget: int, constraints=None):
        super().__init__(space, seed, budget)
        dimensions = len(space.axes)
        self.generation_size = 4 + int(3 * np.log(dimensions))  # CMA-ES's default population

    def _fresh(self) -> CMA:
        dimensions = len(self.space.axes)
        mean = np.clip(self.space.to_unit(self.space.baseline), 0.0, 1.0)
        bounds = np.tile([0.0, 1.0], (dimensions, 1))
        return CMA(mean=mean, sigma=INITIAL_SIGMA, bounds=bounds, seed=self.seed, population_size=self.generation_size)

    def propose(self, generation: int, history: list[Told]) -> list[np.ndarray]:
        optimiser = self._fresh()
        for past in range(1, generation):
            told = sorted((c for c in history if c.generation == past), key=lambda c: c.id)
            if len(told) != self.generation_size:
                continue  # cut short (by the budget or the proposal cap of an earlier run): nothing to learn
            optimiser.tell([(self.space.to_unit(c.values), c.score) for c in told])
        optimiser.reseed_rng(generation_seed(self.seed, generation))
        return [self.space.from_unit(optimiser.ask()) for _ in range(self.generation_size)]
