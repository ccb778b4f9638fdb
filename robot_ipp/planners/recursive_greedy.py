"""Recursive greedy (Chekuri & Pal, FOCS 2005), adapted to IPP as in the paper (Section V.C).

RG(s, t, B, X, i) returns a walk s -> t of cost <= B that is good given the samples X already
taken:

    P = the shortest leg s -> t;  if i == 0: return P
    for every middle vertex v and every budget split B1 on the grid:
        P1 = RG(s, v, B1, X, i - 1)
        P2 = RG(v, t, B - C(P1), X + samples(P1), i - 1)     # the second half knows the first
        keep P1 + P2 if it gains more than the best so far
    return the best

Gains are f_D increments of the incremental evaluator carried down the recursion, so "X +
samples(P1)" is the evaluator after P1 and samples are taken every d metres along the joined walk
(the reward counts samples along edges). The second half gets the budget P1 left (B - C(P1)),
which is never less than Chekuri and Pal's B - B1. Splits: B1 = C(s -> v), C(s -> v) + step,
C(s -> v) + 2 step, ... (step = ``split_step``, 1 m by default) and last B - C(v -> t).

Exact shortcuts that leave the answer unchanged: at depth 1 the halves are shortest legs, so the
split only decides feasibility and RG(s, t, B, X, 1) is the best single detour s -> v -> t with
C <= B (computed once per (X, s, t) for all budgets); a first half P1 that several splits share
is tried once. Depth I = 2 (the paper's setting) by default; the cost grows as (n B / step)^I.
"""

from __future__ import annotations

import bisect
import math
import time
from dataclasses import dataclass

import numpy as np

from robot_ipp.env import BUDGET_EPS
from robot_ipp.errors import UserError
from robot_ipp.planners import PlanResult, Problem, Progress
from robot_ipp.planners.walks import WalkSpace

MAX_DEPTH = 6
"""the deepest recursion --depth may ask for"""
MAX_SPLITS = 10_000
"""the most budget splits (B / --split-step) a recursion level may try"""


@dataclass(frozen=True)
class RGOptions:
    """Options of the recursive-greedy planner."""

    depth: int = 2
    """recursion depth I (the paper: 2)."""
    split_step: float = 1.0
    """budget-split grid step [m]."""


class _RecursiveGreedy:
    def __init__(self, problem: Problem, opts: RGOptions):
        if not 0 <= opts.depth <= MAX_DEPTH:
            raise UserError(f"rg needs --depth from 0 to {MAX_DEPTH} (the paper: 2; each level multiplies the work by "
                            f"the vertices times the budget splits), got {opts.depth}")
        if not (opts.split_step > 0 and math.isfinite(opts.split_step)) or problem.budget / opts.split_step > MAX_SPLITS:
            raise UserError(f"rg needs a finite --split-step > 0 m that cuts the budget into at most {MAX_SPLITS} "
                            f"splits (at least {problem.budget / MAX_SPLITS:.3g} m here), got {opts.split_step}")
        self.space = WalkSpace(problem)
        self.dist = self.space.dist
        self.end = problem.end
        self.n = problem.world.n_vertices
        self.step = float(opts.split_step)
        self.ev = problem.model.evaluator(problem.start)
        self._detours: dict[tuple, tuple[list[float], list[tuple[float, tuple[int, ...]]]]] = {}
        self.evaluations = 0

    # -- evaluator helpers: gains of tails appended to the current walk -----------------------
    def gain(self, tail: tuple[int, ...]) -> float:
        ev = self.ev
        mark, f0 = ev.mark(), ev.f
        for v in tail:
            ev.step(v)
        g = ev.f - f0
        ev.rewind(mark)
        self.evaluations += 1
        return g

    def legs(self, *stops: int) -> tuple[int, ...]:
        """The tail (without its first vertex) of the walk through ``stops`` by shortest legs."""
        return tuple(self.space.join(list(stops))[1:])

    def middles(self, s: int, t: int, budget: float):
        """Middle vertices v of a split s -> v -> t that fit the budget (v_t only as t itself), and
        that the walk space reaches (a finite s -> v -> t: where v_t cuts the graph, not every
        vertex is, even with an unbounded budget)."""
        d = self.dist
        for v in range(self.n):
            via = d[s, v] + d[v, t]
            if (v != self.end or v == t) and np.isfinite(via) and via <= budget + BUDGET_EPS:
                yield v

    # -- the recursion --------------------------------------------------------------------------
    def solve(self, s: int, t: int, budget: float, depth: int) -> tuple[float, tuple[int, ...]] | None:
        """(gain, tail) of RG(s, t, budget, X = the evaluator's walk, depth); None if infeasible."""
        if self.dist[s, t] > budget + BUDGET_EPS:
            return None
        return self.solve_feasible(s, t, budget, depth)

    def solve_feasible(self, s: int, t: int, budget: float, depth: int) -> tuple[float, tuple[int, ...]]:
        """``solve`` where the shortest leg s -> t is known to fit the budget."""
        if depth == 0:
            tail = self.legs(s, t)
            return self.gain(tail), tail
        if depth == 1:
            return self._best_detour(s, t, budget)
        best = self.solve_feasible(s, t, budget, depth - 1)
        ev = self.ev
        for v in self.middles(s, t, budget):
            tried: set[tuple[int, ...]] = set()
            b1, b1_max = self.dist[s, v], budget - self.dist[v, t]
            while b1 <= b1_max + BUDGET_EPS:
                first = self.solve(s, v, b1, depth - 1)
                b1 = b1_max if b1 < b1_max and b1 + self.step > b1_max else b1 + self.step
                if first is None or first[1] in tried:
                    continue
                tried.add(first[1])
                mark = ev.mark()
                for u in first[1]:
                    ev.step(u)
                second = self.solve(v, t, budget - ev.cost + mark.cost, depth - 1)
                if v == self.end and second is not None:
                    # at v = v_t the first half has arrived: the walk ends there (a second half would
                    # pass v_t). The second half is still solved, as the kept runs' effort counts its
                    # evaluations; its gain is >= 0, so dropping it never changes a winner there
                    second = (0.0, ())
                ev.rewind(mark)
                if second is not None and first[0] + second[0] > best[0]:
                    best = (first[0] + second[0], first[1] + second[1])
        return best

    def _best_detour(self, s: int, t: int, budget: float) -> tuple[float, tuple[int, ...]]:
        """RG at depth 1: the best s -> v -> t by shortest legs with cost <= budget."""
        key = (tuple(self.ev.path), s, t)
        if key not in self._detours:
            cands = []
            for v in self.middles(s, t, np.inf):
                tail = self.legs(s, v, t)
                cands.append((float(self.dist[s, v] + self.dist[v, t]), self.gain(tail), tail))
            cands.sort(key=lambda c: c[0])
            costs: list[float] = []
            running: list[tuple[float, tuple[int, ...]]] = []
            best: tuple[float, tuple[int, ...]] = (-np.inf, ())
            for cost, g, tail in cands:
                if g > best[0]:
                    best = (g, tail)
                costs.append(cost)
                running.append(best)
            self._detours[key] = (costs, running)
        costs, running = self._detours[key]
        i = bisect.bisect_right(costs, budget + BUDGET_EPS) - 1
        return running[i]  # i >= 0: the caller checked that the direct leg (v = s) fits


def plan_rg(problem: Problem, rng: np.random.Generator, opts: RGOptions, progress: Progress | None = None) -> PlanResult:
    t0 = time.perf_counter()
    rg = _RecursiveGreedy(problem, opts)
    f0 = rg.ev.f
    gain, tail = rg.solve_feasible(problem.start, problem.end, problem.budget, opts.depth)  # Problem checked it fits
    path = [problem.start, *tail]
    if progress is not None:
        progress(1, 1, {"best_mi": f0 + gain})
    mi = problem.model.f(path)
    return PlanResult(path, mi, problem.world.check_path(path), time.perf_counter() - t0, None,
                      {"evaluations": rg.evaluations, "depth": opts.depth, "split_step": opts.split_step}, rg.evaluations)
