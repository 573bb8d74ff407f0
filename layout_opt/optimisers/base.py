"""What every optimiser is: it proposes whole generations of design vectors and never stores.

An optimiser's proposals are a function of the seed, the generation number and the history of
finished candidates only (the journal), so a resumed run proposes exactly what an uninterrupted
one would. The run loop, not the optimiser, evaluates and journals; it checks the geometric
constraints of every proposal, and an optimiser given them (`constraints`) may check them too
while proposing, to spend the evaluations on admissible layouts.
"""

from typing import NamedTuple

import numpy as np

from ..constraints import Violation, first_violation

REJECTED_PENALTY = 1000.0  # score offset of a layout that breaks a geometric constraint
REQUIRED_PENALTY = 100.0  # score offset of a layout whose required points are not feasible


class Told(NamedTuple):
    """One finished candidate as an optimiser sees it."""

    id: int
    generation: int
    values: np.ndarray  # design vector, axis order of the design space
    status: str  # "ok", "rejected:<constraint>" or "infeasible:<condition>"
    feasible_m3: float | None
    violation: float  # how far a constraint is broken (m, or points); 0 when met
    relocation_m: float | None = None  # relocation effort against the baseline [m]

    @property
    def score(self) -> float:
        """To minimise: minus the feasible volume, or a penalty that grows with the violation."""
        if self.status == "ok":
            return -float(self.feasible_m3)
        offset = REJECTED_PENALTY if self.status.startswith("rejected") else REQUIRED_PENALTY
        return offset + float(self.violation)

    @property
    def evaluated(self) -> bool:
        """The evaluator ran on it (it counts against the budget)."""
        return not self.status.startswith("rejected")


def generation_seed(seed: int, generation: int) -> int:
    """The random seed of one generation: from (seed, generation) only."""
    return int(np.random.SeedSequence([seed, generation]).generate_state(1)[0])


def best_told(history: list[Told]) -> Told | None:
    """The evaluated candidate with the lowest score (ties: lowest id), or None."""
    evaluated = [c for c in history if c.evaluated]
    return min(evaluated, key=lambda c: (c.score, c.id)) if evaluated else None


class Optimiser:
    """Base of the optimisers. `generation_size` is fixed for a run, whatever the workers.

    `constraints`: the experiment's constraints (floor, keep-out, clearance), for optimisers
    that check proposals before handing them over; None leaves every check to the run loop.
    """

    name = "base"
    generation_size: int
    plans_by_budget = False  # True: the budget shapes the proposals, so a run cannot be extended

    def __init__(self, space, seed: int, budget: int, constraints=None):
        self.space, self.seed, self.budget, self.constraints = space, seed, budget, constraints

    @property
    def shaping(self) -> dict:
        """Settings beyond method, seed and axes that shape the proposals (kept in the journal)."""
        return {"budget": self.budget} if self.plans_by_budget else {}

    def violation(self, values) -> Violation | None:
        """The geometric constraint the layout `values` breaks (as the run loop will find), or None."""
        if self.constraints is None:
            return None
        return first_violation(self.space.layout(values), self.space.movable_obstacles, self.constraints)

    def propose(self, generation: int, history: list[Told]) -> list[np.ndarray]:
        """Design vectors of `generation` (>= 1) given every earlier candidate; [] when done."""
        raise NotImplementedError
