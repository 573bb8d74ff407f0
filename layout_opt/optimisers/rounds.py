"""Rounds: a large budget spent on the whole global-then-local chain of `auto` again and again.

One chain (space-filling sample, block moves, CMA-ES episodes, polish) of about `ROUND`
evaluations settles in one basin of a multimodal layout problem; given more evaluations it
stays there. So a budget of `ROUNDS_FROM` or more (with movable obstacles) is cut into rounds:
independent chains of `ROUND` evaluations, each from its own fresh Sobol points (its own seed)
and seeing only its own candidates and the baseline, then a final chain of the rest (at least
`FINAL_SHARE` of the budget) that sees every earlier candidate, skips the sample and starts its
block moves, search and polish from the best layout of all.

A round's extent follows from the journal: it ends with the generation in which its chain has
spent its budget (the baseline counted, as in a run of its own). A chain sees its round's
generations renumbered from 1; the final chain sees every earlier candidate as generation 0,
beside the baseline (`auto` counts generation 0 as one evaluation, whatever it holds).
"""

from collections import defaultdict
from typing import NamedTuple

import numpy as np

from .base import Told

ROUND = 300  # evaluations of one independent round (a chain's baseline counted)
ROUNDS_FROM = 2 * ROUND  # budgets from this many evaluations on are spent in rounds
FINAL_SHARE = 0.25  # of the budget at least, for the final chain from the best layout of all


class Round(NamedTuple):
    index: int  # 0, 1, ...; the final chain has the last
    first: int  # its first generation
    budget: int  # its chain's evaluations, the baseline counted
    final: bool


def independent_rounds(budget: int) -> int:
    """How many independent rounds of `ROUND` evaluations come before the final chain."""
    final = max(ROUND, round(FINAL_SHARE * budget))
    return max(1, (budget - final) // ROUND)


def round_seed(seed: int, index: int) -> int:
    """The seed of round `index`'s chain: from (seed, index) only."""
    return int(np.random.SeedSequence([seed, index, 0x726F756E64]).generate_state(1)[0])


def current_round(budget: int, generation: int, history: list[Told]) -> Round:
    """The round that `generation` belongs to, from the evaluations of the generations before it."""
    evaluated = defaultdict(int)
    for candidate in history:
        evaluated[candidate.generation] += candidate.evaluated
    rounds = independent_rounds(budget)
    index, first, spent, before = 0, 1, 1, evaluated[0]  # a chain counts its baseline
    for number in range(1, generation):
        if index == rounds:
            break
        spent += evaluated[number]
        if spent >= ROUND:
            index, first, spent, before = index + 1, number + 1, 1, before + spent - 1
    if index < rounds:
        return Round(index, first, ROUND, False)
    return Round(index, first, budget - before + 1, True)  # the rest of the budget


def round_history(chosen: Round, history: list[Told]) -> list[Told]:
    """What the chain of `chosen` sees: its own generations renumbered from 1, and the baseline
    (independent round) or every earlier candidate (final chain) as generation 0."""
    seen = []
    for candidate in history:
        if candidate.generation >= chosen.first:
            seen.append(candidate._replace(generation=candidate.generation - chosen.first + 1))
        elif candidate.generation == 0 or chosen.final:
            seen.append(candidate._replace(generation=0))
    return seen
