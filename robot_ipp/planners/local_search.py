"""Local search on one walk: hill climbing (or annealing) with the GA's mutation (the RL planner's ``polish``).

Each trial replaces a random sub-walk of the current walk by a random feasible detour
(``WalkSpace.mutate``, the genetic algorithm's mutation operator), or with probability ``shift``
first cuts another sub-walk to its shortest leg so that the detour can spend what that saved
(``WalkSpace.shift``). The classic climb (``ClimbRule()``) keeps the result only if its f_D is
higher. ``ClimbRule`` adds three changes, each off in the classic climb:

- ``fresh``: the detour prefers vertices the rest of the walk does not visit (``mutate``'s
  ``fresh``), not only those the detour itself has not;
- ``distinct``: a trial scores a walk this climb has not scored before: a mutant already scored
  is drawn again, up to ``REDRAWS`` times (the classic climb spends the trial on it unscored);
- ``anneal``: simulated annealing from that temperature [nats], falling linearly to 0 over the
  climb's trials: a walk ``delta`` nats worse than the current one is taken with probability
  exp(delta / T), so the climb can leave a local optimum early and settles as T falls.

Whatever the rule, the answer is the best walk scored, a valid answer (v_s -> v_t within the
budget, meeting v_t only at its end) whose f_D is at least the start's. A walk the RL planner
found by exploration may sit just below a better neighbour that a single detour reaches; this
finds such neighbours for the cost of scoring ``trials`` walks.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from robot_ipp.planners import Problem
from robot_ipp.planners.walks import WalkSpace

REDRAWS = 50
"""with ``ClimbRule.distinct``: mutants drawn at most per trial; a trial whose draws are all walks
scored before scores none (a neighbourhood the climb has used up)."""


class ClimbRule(NamedTuple):
    """How a climb moves (see the module's docstring); the defaults are the classic climb."""

    shift: float = 0.0
    """the probability that a trial is ``WalkSpace.shift`` instead of the GA's mutation; at 0 no
    draw is made for it."""
    fresh: bool = False
    """detours prefer vertices the rest of the walk does not visit."""
    distinct: bool = False
    """each trial scores a walk not scored before in this climb (up to ``REDRAWS`` draws)."""
    anneal: float = 0.0
    """the annealing temperature [nats] at the first trial, falling linearly to 0; 0: strict gains
    only, no draw made for acceptance."""


CLASSIC = ClimbRule()
"""the classic climb: the GA's mutation alone, strict gains, a trial spent on a walk scored before"""


class Climb(NamedTuple):
    """The best walk of the climb, its f_D [nats], and (trial, f_D) of every trial that raised the best."""

    path: list[int]
    mi: float
    steps: list[tuple[int, float]]


def hill_climb(problem: Problem, walk: list[int], rng: np.random.Generator, trials: int,
               stop: Callable[[int, float], bool] | None = None, rule: ClimbRule = CLASSIC) -> Climb:
    """``trials`` mutation trials from ``walk`` (a valid answer of ``problem``) under ``rule``.
    ``stop(trial, best f_D so far)``, when given, is asked before each trial; True ends the climb
    there, as a climb of that many trials would have ended (without ``anneal``: the temperature
    falls over ``trials``, so an annealing climb stopped early is not a shorter climb). The classic
    rule keeps strict gains only; the draws it makes are the mutations' alone (no draw for a shift
    at ``shift`` 0, none for acceptance at ``anneal`` 0). With ``distinct`` a walk scored before is
    never taken again, the best one included: an annealing climb that has left a walk does not
    step back to it (its score is kept, so the answer is still the best walk scored)."""
    space = WalkSpace(problem)
    cur = best = tuple(walk)
    f_cur = f_best = problem.model.f(list(walk))
    steps: list[tuple[int, float]] = []
    scored: dict[tuple[int, ...], float] = {best: f_best}
    for trial in range(trials if len(best) >= 2 else 0):
        if stop is not None and stop(trial, f_best):
            break
        for _ in range(REDRAWS if rule.distinct else 1):
            move = space.shift if rule.shift and rng.random() < rule.shift else space.mutate
            cand = move(cur, problem.budget, rng, rule.fresh)
            if cand not in scored:
                break
        if cand in scored:
            continue
        f = scored[cand] = problem.model.f(list(cand))
        if f > f_cur:
            cur, f_cur = cand, f
        elif rule.anneal:
            temp = rule.anneal * (1.0 - trial / trials)
            if rng.random() < math.exp((f - f_cur) / temp):
                cur, f_cur = cand, f
        if f > f_best:
            best, f_best = cand, f
            steps.append((trial, f))
    return Climb(list(best), float(f_best), steps)
