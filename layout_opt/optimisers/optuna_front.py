"""The volume / relocation front searched by Optuna's multi-objective samplers through ask/tell.

`nsga2` (NSGA-II) and `motpe` (TPE over both objectives). Each generation a fresh in-memory
Optuna study is filled with every finished candidate: its design in the unit cube, its two
objectives (feasible volume, maximised; relocation effort, minimised) and one constraint value
(0 for a candidate that meets every constraint, else its penalty score, so a smaller violation
ranks better among the infeasible; Optuna's samplers read it from the trial, as `set_constraint`
leaves it). A sampler seeded from (seed, generation) then asks the generation's trials, made
admissible (`admissible`): a draw that breaks floor, keep-out or clearance is handed over
(journaled as rejected) with its repair, the breaking obstacle's axes drawn again and the rest of
the draw kept. (Bisection towards the baseline instead, measured on
`experiments/trade_off_satellite.yaml`, crowded the front's cheap end and lost up to 12% of its
hypervolume.) Proposals depend on the seed and the journal only; Optuna keeps nothing.
"""

import warnings

import numpy as np
import optuna
from optuna.distributions import FloatDistribution
from optuna.exceptions import ExperimentalWarning
from optuna.samplers import NSGAIISampler, TPESampler
from optuna.trial import create_trial

from .admissible import admissible_proposals
from .base import Optimiser, Told, generation_seed

GENERATION_SIZE = 10


class OptunaFront(Optimiser):
    """Base of the multi-objective optimisers: the study rebuilt from the journal, then asked."""

    generation_size = GENERATION_SIZE

    def sampler(self, seed: int):
        raise NotImplementedError

    def trial_attrs(self, told: Told) -> dict:
        """Extra system attributes the sampler needs on a past trial."""
        return {}

    def propose(self, generation: int, history: list[Told]) -> list[np.ndarray]:
        optuna.logging.set_verbosity(optuna.logging.WARNING)
        names = [f"u{k}" for k in range(len(self.space.axes))]
        distributions = {name: FloatDistribution(0.0, 1.0) for name in names}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ExperimentalWarning)
            study = optuna.create_study(directions=["maximize", "minimize"], sampler=self.sampler(generation_seed(self.seed, generation)))
            for told in sorted(history, key=lambda c: c.id):
                ok = told.status == "ok"
                unit = np.clip(self.space.to_unit(told.values), 0.0, 1.0)
                study.add_trial(create_trial(
                    params=dict(zip(names, map(float, unit))), distributions=distributions,
                    values=[float(told.feasible_m3) if ok else 0.0, float(told.relocation_m or 0.0)],
                    constraints={"penalty": 0.0 if ok else told.score}, system_attrs=self.trial_attrs(told),
                ))
            draw = lambda: self.space.from_unit([study.ask(distributions).params[name] for name in names])  # noqa: E731
            if self.constraints is None:
                return [draw() for _ in range(self.generation_size)]
            rng = np.random.default_rng([self.seed, generation])  # for the repairs
            return admissible_proposals(draw, self.generation_size, self, rng=rng)


class Nsga2(OptunaFront):
    """NSGA-II: our generation g >= 1 is its generation g - 1 (the baseline joins its first)."""

    name = "nsga2"

    def sampler(self, seed: int):
        return NSGAIISampler(population_size=self.generation_size, seed=seed)

    def trial_attrs(self, told: Told) -> dict:
        return {NSGAIISampler._get_generation_key(): max(told.generation - 1, 0)}


class MoTpe(OptunaFront):
    """Multi-objective TPE (multivariate): random for its first `n_startup_trials`, then modelled."""

    name = "motpe"

    def sampler(self, seed: int):
        return TPESampler(seed=seed, multivariate=True)
