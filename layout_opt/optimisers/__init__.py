"""The optimisers, by name: each proposes generations of layouts (see `base.Optimiser`).

`OPTIMISERS` names each optimiser's module and class as text, so that the names (`METHODS`, what
the experiment file and `--method` accept) are known without importing an optimiser: those pull
in the collision stack, which the command line's start-up avoids. An optimiser is imported when a
run makes it. A new optimiser is its module in this package and its line in `OPTIMISERS`.
"""

import importlib

OPTIMISERS = {  # method name -> "module.Class" in this package
    "auto": "auto.Auto",
    "cmaes": "cma_es.CmaEs",
    "exhaustive": "exhaustive.Exhaustive",
    "refine": "refine.Refine",
    "motpe": "optuna_front.MoTpe",
    "nsga2": "optuna_front.Nsga2",
}
METHODS = tuple(OPTIMISERS)
FRONT_METHOD = "motpe"  # what auto means with `objective.trade_off` (experiments/pareto_front.py measures why)
_BASE = ("Optimiser", "Told", "generation_seed")  # the vocabulary of `base`, imported on first use


def optimiser_class(method: str) -> type:
    """The `base.Optimiser` subclass of `method`; a clear error lists the valid names."""
    if method not in OPTIMISERS:
        raise ValueError(f"unknown optimiser '{method}'; choose one of: {', '.join(OPTIMISERS)}")
    module, _, name = OPTIMISERS[method].partition(".")
    return getattr(importlib.import_module(f".{module}", __name__), name)


def make_optimiser(method: str, space, seed: int, budget: int, constraints=None):
    """The optimiser `method` over `space`.

    `constraints` (the experiment's): checked while proposing by the optimisers that do (auto).
    """
    return optimiser_class(method)(space, seed, budget, constraints)


def __getattr__(name: str):
    if name not in _BASE:
        raise AttributeError(f"module '{__name__}' has no attribute '{name}'")
    return getattr(importlib.import_module(".base", __name__), name)


__all__ = ["FRONT_METHOD", "METHODS", "OPTIMISERS", "Optimiser", "Told", "generation_seed", "make_optimiser", "optimiser_class"]
