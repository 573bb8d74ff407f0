"""The settings of a run (`mss-layout optimise` flags over the experiment's `optimiser` keys).

A module of its own, without the search stack, so that run.json can be checked (and a folder
that is no run refused) without importing Optuna or the evaluator.
"""

from dataclasses import dataclass

# The executors a run may use, listed once (the experiment file, the flags and `make_executor`
# check against these); the methods are `layout_opt.optimisers.METHODS`.
EXECUTORS = ("local", "dask")


@dataclass(frozen=True)
class RunSettings:
    method: str
    budget: int
    seed: int
    workers: int
    executor: str = "local"  # "local" or "dask"; where candidates run, never what they are
    scheduler: str | None = None  # Dask scheduler address, or "local" for a LocalCluster

    def __post_init__(self):
        """Refuse wrong types here (a hand-edited run.json: `read_info` names the file), not as a
        TypeError deep in the run."""
        for name, kind in (("method", str), ("budget", int), ("seed", int), ("workers", int), ("executor", str), ("scheduler", (str, type(None)))):
            value = getattr(self, name)
            if not isinstance(value, kind) or isinstance(value, bool):
                raise TypeError(f"{name} must be {'a whole number' if kind is int else 'text'}, not {value!r}")
