"""The optimisers, by name: each proposes generations of layouts (see `base.Optimiser`)."""

from .auto import Auto
from .base import Optimiser, Told, generation_seed
from .cma_es import CmaEs
from .exhaustive import Exhaustive
from .optuna_front import MoTpe, Nsga2
from .refine import Refine

OPTIMISERS = {"auto": Auto, "cmaes": CmaEs, "exhaustive": Exhaustive, "refine": Refine, "motpe": MoTpe, "nsga2": Nsga2}
FRONT_METHOD = "motpe"  # what auto means with `objective.trade_off` (experiments/pareto_front.py measures why)


def make_optimiser(method: str, space, seed: int, budget: int, constraints=None) -> Optimiser:
    """The optimiser `method` over `space`; a clear error lists the valid names.

    `constraints` (the experiment's): checked while proposing by the optimisers that do (auto).
    """
    if method not in OPTIMISERS:
        raise ValueError(f"unknown optimiser '{method}'; choose one of: {', '.join(OPTIMISERS)}")
    return OPTIMISERS[method](space, seed, budget, constraints)


__all__ = ["Optimiser", "Told", "generation_seed", "make_optimiser", "OPTIMISERS", "FRONT_METHOD"]
