"""CMA-ES episodes with restarts, rebuilt from the journal, proposing admissible layouts only.

An episode is one CMA-ES (the `cmaes` package) in the unit cube of the design space. It is
told each of its finished generations whose evaluated candidates fill its population (a
generation cut short by the budget, or by the constraints, is skipped), and it ends when
`cmaes` says it should stop or when its best has not improved for a while; the next episode
starts where `Episodes.start` says, with the population grown by `growth` (IPOP-CMA-ES:
restarts with a doubled population search ever more globally). Proposals are drawn with the
generation's random seed and made admissible (`admissible`), broken draws handed over to be
journaled as rejected.
"""

from dataclasses import dataclass

import numpy as np
from cmaes import CMA

from .admissible import admissible_proposals
from .base import Told, best_told, generation_seed


def default_population(dimensions: int) -> int:
    """CMA-ES's default population for `dimensions` axes."""
    return 4 + int(3 * np.log(dimensions))


@dataclass(frozen=True)
class Episodes:
    """How the episodes of one chain of CMA-ES runs start."""

    sigma: float  # initial step size, unit-cube coordinates
    population: int  # of the first episode
    growth: int = 2  # population factor from one episode to the next
    distinct: float = 0.25  # a restart starts from the best layout this far (max-norm, unit cube) from every earlier episode's best

    def stall_generations(self, dimensions: int, population: int) -> int:
        """Generations without a better episode best after which the episode restarts."""
        return 5 + int(np.ceil(10 * dimensions / population))


class _Episode:
    def __init__(self, space, episodes: Episodes, index: int, mean_unit: np.ndarray):
        self.population = episodes.population * episodes.growth**index
        bounds = np.tile([0.0, 1.0], (len(space.axes), 1))
        self.cma = CMA(mean=np.clip(mean_unit, 0.0, 1.0), sigma=episodes.sigma, bounds=bounds, population_size=self.population)
        self.best, self.stalled = np.inf, 0

    def tell(self, members: list[Told], to_unit) -> None:
        self.cma.tell([(to_unit(c.values), c.score) for c in members])
        best = min(c.score for c in members)
        self.best, self.stalled = (best, 0) if best < self.best else (self.best, self.stalled + 1)


def _start(space, episodes: Episodes, history: list[Told], earlier_bests: list[np.ndarray]) -> np.ndarray:
    """Unit-cube mean of a new episode: the best evaluated layout far from every earlier episode's best."""
    ranked = sorted((c for c in history if c.evaluated), key=lambda c: (c.score, c.id))
    for candidate in ranked:
        unit = np.clip(space.to_unit(candidate.values), 0.0, 1.0)
        if all(np.abs(unit - earlier).max() >= episodes.distinct for earlier in earlier_bests):
            return unit
    return np.clip(space.to_unit(ranked[0].values), 0.0, 1.0) if ranked else np.full(len(space.axes), 0.5)


def propose_episodes(optimiser, episodes: Episodes, generation: int, generations: dict[int, list[Told]], history: list[Told]) -> list[np.ndarray]:
    """Proposals of `generation` for the episode chain whose earlier generations are `generations`.

    The random numbers come from (seed, generation) only: `cmaes` draws them in `ask`, and
    the generator is reseeded before the first.

    `generations`: generation number -> its finished candidates, for this chain's generations
    only (in order); `history`: every finished candidate before `generation` (for restarts).
    """
    space, dimensions = optimiser.space, len(optimiser.space.axes)
    numbers = sorted(generations)
    before = lambda g: [c for c in history if c.generation < g]  # noqa: E731
    first = numbers[0] if numbers else generation
    bests: list[np.ndarray] = []
    episode = _Episode(space, episodes, 0, _start(space, episodes, before(first), bests))
    for number in numbers:
        members = sorted((c for c in generations[number] if c.evaluated), key=lambda c: c.id)
        if len(members) == episode.population:
            episode.tell(members, space.to_unit)
        stop = episode.cma.should_stop() or episode.stalled >= episodes.stall_generations(dimensions, episode.population)
        if stop:
            found = best_told([c for g in numbers if g <= number for c in generations[g]])
            bests.append(np.clip(space.to_unit(found.values), 0.0, 1.0) if found else episode.cma.mean)
            episode = _Episode(space, episodes, len(bests), _start(space, episodes, before(number + 1), bests))
    episode.cma.reseed_rng(generation_seed(optimiser.seed, generation))
    draw = lambda: space.from_unit(episode.cma.ask())  # noqa: E731
    best = best_told(history)
    anchors = (space.from_unit(episode.cma.mean), best.values if best is not None else None)
    return admissible_proposals(draw, episode.population, optimiser, anchors)
