"""The optimisers, by name: each proposes generations of layouts (see `base.Optimiser`)."""

from .base import Optimiser, Told, generation_seed
from .cma_es import CmaEs
from .exhaustive import Exhaustive
from .refine import Refine

OPTIMISERS = {"cmaes": CmaEs, "exhaustive": Exhaustive, "refine": Refine}


def make_optimiser(method: str, space, seed: int, budget: int) -> Optimiser:
    """The optimiser `method` over `space`; a clear error lists the valid names."""
    if method not in OPTIMISERS:
        raise ValueError(f"unknown optimiser '{method}'; choose one of: {', '.join(OPTIMISERS)}")
    return OPTIMISERS[method](space, seed, budget)


__all__ = ["Optimiser", "Told", "generation_seed", "make_optimiser", "OPTIMISERS"]
