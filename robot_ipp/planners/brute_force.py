"""Brute force: exhaustive depth-first search over the walks from v_s (the paper's tree search).

A branch ends when it reaches v_t (as the paper's episodes do) or when no neighbour can still
reach v_t within the budget left (pruned with the shortest path to v_t). Walks are scored with
the incremental evaluator, each child reusing its parent's state (mark / rewind), so a node costs
one edge's samples. ``time_limit`` returns the best walk so far marked ``complete = False`` (the shortest walk to v_t
if none had reached it yet). The clock is read after every node, so the search stops within one
node of the limit even where a node is slow (a node's evaluator step grows with the walk's
samples); progress is reported every ``CHECK_EVERY`` nodes.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from robot_ipp.env import BUDGET_EPS
from robot_ipp.errors import UserError
from robot_ipp.planners import PlanResult, Problem, Progress

CHECK_EVERY = 4096
"""nodes between two progress reports"""

_now = time.perf_counter
"""the clock the time limit is read from (a test's fake clock replaces it)"""


@dataclass(frozen=True)
class BruteOptions:
    """Options of the brute-force planner."""

    time_limit: float | None = None
    """stop after this many seconds and return the best walk so far [s]; None: run to the end."""


def plan_brute(problem: Problem, rng: np.random.Generator, opts: BruteOptions, progress: Progress | None = None) -> PlanResult:
    if opts.time_limit is not None and not opts.time_limit >= 0:
        raise UserError(f"--time-limit must be >= 0 seconds, got {opts.time_limit}")
    t0 = _now()
    world, end, budget = problem.world, problem.end, problem.budget + BUDGET_EPS
    nbrs, el, sp = world.neighbours, world.edge_length, world.shortest
    ev = problem.model.evaluator(problem.start)
    best_f, best_path = (ev.f, [problem.start]) if problem.start == end else (-np.inf, None)
    walks = nodes = 0
    complete = True
    deadline = None if opts.time_limit is None else t0 + opts.time_limit

    # explicit stack of (mark, remaining neighbours) so deep walks never hit Python's recursion limit
    stack = [(ev.mark(), iter(nbrs[problem.start]))]
    while stack:
        mark, it = stack[-1]
        a = next(it, None)
        if a is None:
            stack.pop()
            if stack:
                ev.rewind(stack[-1][0])
            continue
        u = ev.path[-1]
        if ev.cost + el[(u, a)] + sp[a, end] > budget:
            continue
        ev.step(a)
        nodes += 1
        if a == end:
            walks += 1
            if ev.f > best_f:
                best_f, best_path = ev.f, list(ev.path)
            ev.rewind(mark)
        else:
            stack.append((ev.mark(), iter(nbrs[a])))
        if progress is not None and nodes % CHECK_EVERY == 0:
            progress(walks, 0, {"best_mi": best_f, "nodes": nodes})
        if deadline is not None and _now() > deadline:
            complete = False
            break
    if best_path is None:  # stopped before any walk reached v_t: the shortest one (it fits: checked upstream)
        best_path = world.shortest_path(problem.start, end)
        best_f = problem.model.f_direct(best_path)
    cost = world.check_path(best_path)
    return PlanResult(best_path, float(best_f), cost, _now() - t0, None,
                      {"complete": complete, "walks": walks, "nodes": nodes}, walks)
