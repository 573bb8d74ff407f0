"""What every optimiser is: it proposes whole generations of design vectors and never stores.

An optimiser's proposals are a function of the seed, the generation number and the history of
evaluated candidates only (the journal), so a resumed run proposes exactly what an uninterrupted
one would. The run loop, not the optimiser, checks constraints, evaluates and journals.
"""

from typing import NamedTuple

import numpy as np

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


def generation_seed(seed: int, generation: int) -> int:
    """The random seed of one generation: from (seed, generation) only."""
    return int(np.random.SeedSequence([seed, generation]).generate_state(1)[0])


class Optimiser:
    """Base of the optimisers. `generation_size` is fixed for a run, whatever the workers."""

    name = "base"
    generation_size: int

    def __init__(self, space, seed: int, budget: int):
        self.space, self.seed, self.budget = space, seed, budget

    def propose(self, generation: int, history: list[Told]) -> list[np.ndarray]:
        """Design vectors of `generation` (>= 1) given every earlier candidate; [] when done."""
        raise NotImplementedError
