"""`auto`: global, then local, on admissible layouts only; the default optimiser.

The budget is spent in three stages, chosen by the number of evaluations done before a
generation (so every generation's stage follows from the journal):

1. sample: a scrambled Sobol sequence (`scipy.stats.qmc`) over the design space, inadmissible
   points skipped: a space-filling start that sees every basin of a multimodal layout problem.
2. search: CMA-ES episodes (`restarts`) from the best sampled layout, restarting with a doubled
   population from the best layout far from earlier episodes' (IPOP-CMA-ES) when one stalls.
3. polish: with pulley axes, IPOPT on the tension surrogate (`refine`) from each new best
   layout; otherwise, and in between, a small-step CMA-ES around the best (a constrained local
   search: broken proposals are repaired towards the best, onto the active constraint).

Proposals depend on the seed, the budget and the journal only (the budget shapes the stages,
so it is kept in the journal's run description).
"""

import warnings
from collections import defaultdict
from typing import NamedTuple

import numpy as np
from scipy.stats import qmc

from .admissible import admissible_proposals
from .base import Optimiser, Told, best_told
from .refine import Refine
from .restarts import Episodes, default_population, propose_episodes

SAMPLE_SHARE = 0.2  # of the budget, for the space-filling start ...
SAMPLE_PER_AXIS = 20  # ... but at most this many points per axis
POLISH_SHARE = 0.15  # of the budget, for the local polish at the end
SEARCH_SIGMA = 0.25  # unit-cube step size of the global CMA-ES episodes
POLISH_SIGMA = 0.04  # and of the local one


class Plan(NamedTuple):
    """Evaluations of the stages (the baseline is evaluation 0; search has the rest)."""

    sample: int
    polish: int

    @classmethod
    def for_budget(cls, dimensions: int, budget: int) -> "Plan":
        sample = min(max(2 * dimensions, round(SAMPLE_SHARE * budget)), SAMPLE_PER_AXIS * dimensions)
        return cls(sample, round(POLISH_SHARE * budget))


class Auto(Optimiser):
    name = "auto"
    plans_by_budget = True

    def __init__(self, space, seed: int, budget: int, constraints=None):
        super().__init__(space, seed, budget, constraints)
        dimensions = len(space.axes)
        self.generation_size = default_population(dimensions)
        self.plan = Plan.for_budget(dimensions, budget)
        self.search = Episodes(SEARCH_SIGMA, self.generation_size)
        self.local = Episodes(POLISH_SIGMA, self.generation_size, growth=1, distinct=0.0)
        has_pulleys = any(axis.group == "pulleys" for axis in space.axes)
        self.refine = Refine(space, seed, budget) if has_pulleys else None

    def _stage(self, evaluated_before: int) -> str:
        if evaluated_before <= self.plan.sample:
            return "sample"
        return "polish" if evaluated_before >= self.budget - self.plan.polish else "search"

    def propose(self, generation: int, history: list[Told]) -> list[np.ndarray]:
        members = defaultdict(list)
        for candidate in history:
            members[candidate.generation].append(candidate)
        evaluated, stages = 0, {}
        for number in range(generation + 1):
            stages[number] = self._stage(evaluated)
            evaluated += sum(c.evaluated for c in members[number])
        stage = stages[generation]
        own = {g: members[g] for g in range(1, generation) if stages[g] == stage}
        if stage == "sample":
            return self._sample(own, evaluated)
        if stage == "search":
            return propose_episodes(self, self.search, generation, own, history)
        return self._polish(generation, own, history)

    def _sample(self, own: dict, evaluated_before: int) -> list[np.ndarray]:
        sobol = qmc.Sobol(len(self.space.axes), scramble=True, seed=self.seed)
        drawn = sum(len(c) for c in own.values())
        if drawn:
            sobol.fast_forward(drawn)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # Sobol's balance warning for counts not a power of 2
            draw = lambda: self.space.from_unit(sobol.random(1)[0])  # noqa: E731
            rng = np.random.default_rng([self.seed, drawn])  # for the repairs
            return admissible_proposals(draw, self.plan.sample + 1 - evaluated_before, self, rng=rng)

    def _polish(self, generation: int, own: dict, history: list[Told]) -> list[np.ndarray]:
        """Refine from each new best layout (pulley axes); a local CMA-ES otherwise."""
        refined_from, local = set(), {}
        for number in [*sorted(own), generation]:
            best = best_told([c for c in history if c.generation < number])
            if self.refine is not None and best is not None and best.id not in refined_from:
                refined_from.add(best.id)
                if number == generation:
                    return self.refine.propose(generation, history)
            elif number != generation:
                local[number] = own[number]
        return propose_episodes(self, self.local, generation, local, history)
