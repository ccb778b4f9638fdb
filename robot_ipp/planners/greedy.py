"""The greedy planner of Wei, Frincu & Zheng (IEEE TNSE 2020), as compared in the paper.

Grow a set S of vertices to visit. Each round, every vertex v not yet on the route is scored by
its marginal reward per added cost,

    (f_D(R(S + v)) - f_D(R(S))) / (C(R(S + v)) - C(R(S))),

where R(S) is a Steiner-TSP route v_s -> (S in the best order found) -> v_t on the metric closure
of the walk space (``planners.walks``), expanded back into a graph walk. The best-scoring v whose
route fits the budget joins S; the search stops when no vertex fits or none gains. Samples along
the whole expanded walk count, so a vertex the route already passes gains nothing by joining.

Routes: the visiting order on the metric closure of S u {v_s, v_t} is exact (Held-Karp dynamic
programming; networkx has no exact TSP) for up to ``EXACT_MAX`` = 9 stops, the sizes the paper's
budgets reach (area_one stops at 8, area_two at 7). Above that, networkx's simulated-annealing TSP
(from its greedy tour, best of its swap and insertion moves); a path v_s -> v_t is then a cycle
through a dummy vertex joined to v_s and v_t at zero cost and to every other vertex at a
prohibitive one, cut open at the dummy.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import networkx as nx
import numpy as np

from robot_ipp.env import BUDGET_EPS
from robot_ipp.planners import PlanResult, Problem, Progress
from robot_ipp.planners.walks import WalkSpace

_DUMMY = -1
_MOVES = ("1-1", "1-0")
#: up to this many stops the order is exact (Held-Karp); above, networkx simulated annealing
EXACT_MAX = 9


@dataclass(frozen=True)
class GreedyOptions:
    """Options of the greedy planner."""

    tsp_iterations: int = 10
    """networkx simulated annealing: outer iterations without improvement before it stops."""


class SteinerRouter:
    """Shortest-known walks v_s -> (a set of vertices, any order) -> v_t in the walk space."""

    def __init__(self, space: WalkSpace, start: int, end: int, rng: np.random.Generator, iterations: int):
        self.space, self.start, self.end = space, start, end
        self.rng, self.iterations = rng, iterations
        self.solves = 0

    def route(self, stops: frozenset[int]) -> tuple[list[int], float]:
        """(walk, cost [m]) through every vertex of ``stops``; cost inf when the space cannot."""
        order = self._order(sorted(set(stops) - {self.start, self.end}))
        if order is None:
            return [], np.inf
        walk = self.space.join([self.start, *order, self.end])
        return walk, self.space.world.check_path(walk)

    def _order(self, inner: list[int]) -> list[int] | None:
        d = self.space.dist
        s, t = self.start, self.end
        if any(not np.isfinite(d[s, v]) or not np.isfinite(d[v, t]) for v in inner):
            return None
        if not np.isfinite(d[np.ix_(inner, inner)]).all():  # stops v_t cuts apart: no walk visits both
            return None
        if len(inner) <= 1:
            return inner
        if len(inner) <= EXACT_MAX:
            return self._exact(inner)
        g = nx.Graph()
        nodes = [s, *inner] + ([t] if t != s else [])
        for i, a in enumerate(nodes):
            for b in nodes[i + 1 :]:
                if not np.isfinite(d[a, b]):
                    return None
                g.add_edge(a, b, weight=float(d[a, b]))
        if t != s:
            big = 10.0 * (sum(w for _, _, w in g.edges(data="weight")) + 1.0)
            for v in nodes:
                g.add_edge(_DUMMY, v, weight=0.0 if v in (s, t) else big)
        self.solves += 1
        real = [w for a, b, w in g.edges(data="weight") if _DUMMY not in (a, b)]
        cycles = [nx.approximation.simulated_annealing_tsp(
            g, "greedy", source=s, temp=float(np.mean(real)), move=move, max_iterations=self.iterations,
            seed=int(self.rng.integers(2**31))) for move in _MOVES]
        # the first of the shortest; networkx closes the cycle at the source
        cycle = min(cycles, key=lambda c: sum(g[a][b]["weight"] for a, b in zip(c[:-1], c[1:])))[:-1]
        if t == s:
            return cycle[1:]
        k = cycle.index(_DUMMY)
        seq = cycle[k + 1 :] + cycle[:k]  # the cycle cut open at the dummy: s ... t or t ... s
        if seq[0] == t:
            seq = seq[::-1]
        if seq[0] != s or seq[-1] != t:
            raise AssertionError(f"TSP route {cycle} does not pass the dummy between {s} and {t}")
        return seq[1:-1]

    def _exact(self, inner: list[int]) -> list[int]:
        """The best order by Held-Karp dynamic programming over subsets (exact, O(2^k k^2))."""
        d = self.space.dist
        k = len(inner)
        cost = {(1 << i, i): (d[self.start, v], -1) for i, v in enumerate(inner)}
        for mask in range(1, 1 << k):
            for last in range(k):
                if (mask, last) not in cost:
                    continue
                c0 = cost[(mask, last)][0]
                for nxt in range(k):
                    if mask & (1 << nxt):
                        continue
                    key, c = (mask | (1 << nxt), nxt), c0 + d[inner[last], inner[nxt]]
                    if key not in cost or c < cost[key][0]:
                        cost[key] = (c, last)
        full = (1 << k) - 1
        last = min(range(k), key=lambda i: cost[(full, i)][0] + d[inner[i], self.end])
        order, mask = [], full
        while last != -1:
            order.append(inner[last])
            mask, last = mask & ~(1 << last), cost[(mask, last)][1]
        return order[::-1]


def plan_greedy(problem: Problem, rng: np.random.Generator, opts: GreedyOptions,
                progress: Progress | None = None) -> PlanResult:
    t0 = time.perf_counter()
    space = WalkSpace(problem)
    router = SteinerRouter(space, problem.start, problem.end, rng, opts.tsp_iterations)
    model, budget = problem.model, problem.budget + BUDGET_EPS
    chosen: frozenset[int] = frozenset()
    walk, cost = router.route(chosen)
    f = model.f(walk)
    evaluations, rounds = 1, 0
    candidates = [v for v in range(problem.world.n_vertices) if v not in (problem.start, problem.end)]
    while True:
        on_route = set(walk)
        best = None  # (ratio, v, walk, cost, f)
        for v in candidates:
            if v in chosen or v in on_route or space.dist[problem.start, v] + space.dist[v, problem.end] > budget:
                continue
            w2, c2 = router.route(chosen | {v})
            if c2 > budget:
                continue
            f2 = model.f(w2)
            evaluations += 1
            gain, added = f2 - f, c2 - cost
            if gain <= 0:
                continue
            ratio = gain / added if added > 1e-9 else np.inf
            if best is None or ratio > best[0]:
                best = (ratio, v, w2, c2, f2)
        if best is None:
            break
        _, v, walk, cost, f = best
        chosen = chosen | {v}
        rounds += 1
        if progress is not None:
            progress(rounds, 0, {"best_mi": f, "stops": len(chosen)})
    return PlanResult(walk, float(f), cost, time.perf_counter() - t0, None,
                      {"evaluations": evaluations, "tsp_solves": router.solves, "stops": sorted(chosen)}, evaluations)
