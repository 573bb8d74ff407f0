"""`auto`: global, then local, on admissible layouts only; the default optimiser.

The budget is spent in stages, chosen by the number of evaluations done before a generation
(so every generation's stage follows from the journal):

1. sample (when obstacles move): a scrambled Sobol sequence (`scipy.stats.qmc`) over the design space, inadmissible
   points skipped: a space-filling start that sees every basin of a multimodal layout problem.
2. blocks (two movable obstacles or more): the best layout with one obstacle at a time moved
   anywhere (Sobol points over its axes): the step from a good layout to the best is often one
   whole obstacle moved across the room, which small steps do not take.
   (pulleys alone, instead of 1-2: two generations of `refine` from the baseline, a long step
   towards the optimum of the smooth tension surrogate.)
3. search: CMA-ES episodes (`restarts`) from the best layout so far, restarting with a doubled
   population from the best layout far from earlier episodes' (IPOP-CMA-ES) when one stalls.
4. polish: with obstacles, a compass search (`compass`): every axis pushed to its bounds, or
   onto the constraint in its way, then in halving steps, restarting in another basin when it
   has converged; an optimum against a clearance in a corner of the bounds is found this way,
   and not by small random steps. With pulley axes, IPOPT on the tension surrogate (`refine`)
   from each new best layout, and in between the compass (with obstacles) or (pulleys alone,
   whose optimum lies inside the bounds) a small-step CMA-ES around the best.

A budget of `rounds.ROUNDS_FROM` evaluations or more, with movable obstacles, is spent on this
chain in rounds (`rounds`): independent chains of about 300 evaluations from fresh Sobol points,
then a final one from the best layout of all, without the sample.

Proposals depend on the seed, the budget and the journal only (the budget shapes the stages,
so it is kept in the journal's run description).
"""

import warnings
from collections import defaultdict
from typing import NamedTuple

import numpy as np
from scipy.stats import qmc

from .admissible import admissible_proposals, obstacle_axes
from .base import Optimiser, Told, best_told
from .compass import propose_compass
from .refine import Refine
from .restarts import Episodes, default_population, propose_episodes
from .rounds import ROUNDS_FROM, current_round, round_history, round_seed

SAMPLE_SHARE = 0.2  # of the budget, for the space-filling start ...
SAMPLE_PER_AXIS = 20  # ... but at most this many points per axis
BLOCK_SHARE = 0.3  # of the budget, for moving one obstacle at a time anywhere (two or more obstacles)
BLOCK_DRAWS = 6  # placements of the moved obstacle per block generation
POLISH_SHARE = {"pulleys": 0.4, "obstacles": 0.4, "both": 0.3}  # of the budget, for the polish at the end, by what moves
FIRST_REFINE = 8  # evaluations of refine before the search when pulleys alone move
SEARCH_SIGMA = 0.25  # unit-cube step size of the global CMA-ES episodes when obstacles move ...
PULLEY_SIGMA = 0.15  # ... and when pulleys alone move, from where refine led
POLISH_SIGMA = 0.04  # and of the local one


class Plan(NamedTuple):
    """Evaluations of the stages (the baseline is evaluation 0; search has the rest)."""

    sample: int
    blocks: int
    polish: int
    first_refine: int = 0

    @classmethod
    def for_space(cls, space, budget: int, from_best: bool = False) -> "Plan":
        """No sample without obstacles (pulleys alone: one smooth basin, CMA-ES from the
        baseline) or `from_best` (the final chain of rounds); block moves with two movable
        obstacles or more; a longer polish (the compass search) without pulleys."""
        dimensions, obstacles = len(space.axes), len(moving_obstacles(space))
        sample = min(max(2 * dimensions, round(SAMPLE_SHARE * budget)), SAMPLE_PER_AXIS * dimensions) if obstacles and not from_best else 0
        blocks = round(BLOCK_SHARE * budget) if obstacles >= 2 else 0
        moving = "both" if obstacles and has_pulleys(space) else "obstacles" if obstacles else "pulleys"
        return cls(sample, blocks, round(POLISH_SHARE[moving] * budget), 0 if obstacles else FIRST_REFINE)


def has_pulleys(space) -> bool:
    return any(axis.group == "pulleys" for axis in space.axes)


def moving_obstacles(space) -> list[str]:
    """The movable obstacles that have design axes, in scene order."""
    return [name for name in space.movable_obstacles if obstacle_axes(space, name)]


class Auto(Optimiser):
    name = "auto"
    plans_by_budget = True

    def __init__(self, space, seed: int, budget: int, constraints=None, part: str = "whole"):
        """`part`: "whole" (the run's budget, in rounds if large), "round" (one independent
        round's chain) or "final" (the final chain of rounds, from the best layout of all)."""
        super().__init__(space, seed, budget, constraints)
        dimensions = len(space.axes)
        self.generation_size = default_population(dimensions)
        self.plan = Plan.for_space(space, budget, from_best=part == "final")
        self.obstacles = moving_obstacles(space)
        self.in_rounds = part == "whole" and bool(self.obstacles) and budget >= ROUNDS_FROM
        self.search = Episodes(SEARCH_SIGMA if self.obstacles else PULLEY_SIGMA, self.generation_size)
        self.local = Episodes(POLISH_SIGMA, self.generation_size, growth=1, distinct=0.0)
        self.refine = Refine(space, seed, budget) if has_pulleys(space) else None

    def _stage(self, evaluated_before: int) -> str:
        if evaluated_before <= self.plan.sample:
            return "sample"
        if evaluated_before <= self.plan.sample + self.plan.blocks:
            return "blocks"
        if evaluated_before <= self.plan.first_refine:
            return "refine"
        return "polish" if evaluated_before >= self.budget - self.plan.polish else "search"

    def propose(self, generation: int, history: list[Told]) -> list[np.ndarray]:
        if self.in_rounds:
            chosen = current_round(self.budget, generation, history)
            part = "final" if chosen.final else "round"
            chain = Auto(self.space, round_seed(self.seed, chosen.index), chosen.budget, self.constraints, part)
            return chain.propose(generation - chosen.first + 1, round_history(chosen, history))
        members = defaultdict(list)
        for candidate in history:
            members[candidate.generation].append(candidate)
        evaluated, stages = 0, {}
        for number in range(generation + 1):
            stages[number] = self._stage(evaluated)
            evaluated += 1 if number == 0 else sum(c.evaluated for c in members[number])  # the baseline (or a final chain's past)
        stage = stages[generation]
        own = {g: members[g] for g in range(1, generation) if stages[g] == stage}
        if stage == "sample":
            return self._sample(own, evaluated)
        if stage == "blocks":
            return self._blocks(generation, len(own), history)
        if stage == "refine":
            return self.refine.propose(generation, history)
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

    def _blocks(self, generation: int, index: int, history: list[Told]) -> list[np.ndarray]:
        """The best layout with one obstacle (in turn) placed anywhere: Sobol points over its axes."""
        name = self.obstacles[index % len(self.obstacles)]
        axes = obstacle_axes(self.space, name)
        best = best_told(history)
        start = np.clip(best.values, self.space.low, self.space.high)
        sobol = qmc.Sobol(len(axes), scramble=True, seed=np.random.default_rng([self.seed, generation]))
        rng = np.random.default_rng([self.seed, generation, 1])  # for the repairs

        def draw():
            values = start.copy()
            values[axes] = self.space.low[axes] + sobol.random(1)[0] * (self.space.high[axes] - self.space.low[axes])
            return np.clip(values, self.space.low, self.space.high)

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            return admissible_proposals(draw, BLOCK_DRAWS, self, rng=rng, redraw=[name])

    def _polish(self, generation: int, own: dict, history: list[Told]) -> list[np.ndarray]:
        """Refine from each new best layout (pulley axes) and the compass search in between, or
        a local CMA-ES for pulleys alone; the compass search alone without pulleys."""
        if self.refine is None:
            return propose_compass(self, generation, own, history)
        refined_from, local = set(), {}
        for number in [*sorted(own), generation]:
            best = best_told([c for c in history if c.generation < number])
            if self.refine is not None and best is not None and best.id not in refined_from:
                refined_from.add(best.id)
                if number == generation:
                    return self.refine.propose(generation, history)
            elif number != generation:
                local[number] = own[number]
        if self.obstacles:
            return propose_compass(self, generation, local, history)
        return propose_episodes(self, self.local, generation, local, history)
