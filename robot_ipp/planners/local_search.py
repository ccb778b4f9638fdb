"""Local search on one walk: hill climbing with the GA's mutation (the RL planner's ``polish``).

Each trial replaces a random sub-walk by a random feasible detour (``WalkSpace.mutate``, the
genetic algorithm's mutation operator), or with probability ``shift`` first cuts another sub-walk
to its shortest leg so that the detour can spend what that saved (``WalkSpace.shift``), and keeps
the result only if its f_D is higher. The walk
stays a valid answer throughout (v_s -> v_t within the budget, meeting v_t only at its end), and
its f_D never falls. A walk the RL planner found by exploration may sit just below a better
neighbour that a single detour reaches; this finds such neighbours for the cost of scoring
``trials`` walks.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from robot_ipp.planners import Problem
from robot_ipp.planners.walks import WalkSpace


class Climb(NamedTuple):
    """The walk after hill climbing, its f_D [nats], and (trial, f_D) of every accepted step."""

    path: list[int]
    mi: float
    steps: list[tuple[int, float]]


def hill_climb(problem: Problem, walk: list[int], rng: np.random.Generator, trials: int,
               stop: Callable[[int, float], bool] | None = None, shift: float = 0.0) -> Climb:
    """``trials`` mutation trials from ``walk`` (a valid answer of ``problem``), keeping strict gains.
    ``stop(trial, f_D of the walk so far)``, when given, is asked before each trial; True ends the
    climb there, as a climb of that many trials would have ended. ``shift``: the probability that a
    trial is ``WalkSpace.shift`` (a sub-walk cut short, the budget spent by a detour elsewhere)
    instead of the GA's mutation; at 0 no draw is made for it, so the climb is the mutation's alone."""
    space = WalkSpace(problem)
    best, f_best = tuple(walk), problem.model.f(list(walk))
    steps: list[tuple[int, float]] = []
    scored: dict[tuple[int, ...], float] = {best: f_best}
    for trial in range(trials if len(best) >= 2 else 0):
        if stop is not None and stop(trial, f_best):
            break
        move = space.shift if shift and rng.random() < shift else space.mutate
        cand = move(best, problem.budget, rng)
        if cand in scored:
            continue
        f = scored[cand] = problem.model.f(list(cand))
        if f > f_best:
            best, f_best = cand, f
            steps.append((trial, f))
    return Climb(list(best), float(f_best), steps)
