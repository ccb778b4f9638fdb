"""The walk space every planner searches, and the graph tools the baselines share.

A planner's answer is a walk v_s -> v_t along edges within the budget that meets v_t only at its
end (and at its start for a tour): the paper's episodes end the moment they reach v_t, and the
brute force enumerates exactly those walks, so every planner's answer is comparable with (and on
small graphs never above) the brute-force optimum.

``WalkSpace`` gives the shortest legs inside that space: a leg between two vertices other than
v_t avoids v_t (shortest path in G - v_t); a leg from or to v_t is a plain shortest path, which
meets v_t only at that end.
"""

from __future__ import annotations

from collections.abc import Collection
from functools import cached_property

import networkx as nx
import numpy as np

from robot_ipp.env import BUDGET_EPS


class WalkSpace:
    """Legs and random walks for one problem's graph and terminal vertex."""

    def __init__(self, problem):
        self.problem = problem
        self.world = problem.world
        self.end = problem.end
        self._legs: dict[tuple[int, int], list[int]] = {}

    @cached_property
    def _avoid(self) -> nx.Graph:
        g = self.world.graph.copy()
        g.remove_node(self.end)
        return g

    @cached_property
    def dist(self) -> np.ndarray:
        """(n, n) lengths [m] of the shortest legs inside the walk space (inf: none)."""
        d = np.full((self.world.n_vertices,) * 2, np.inf)
        for s, row in nx.all_pairs_dijkstra_path_length(self._avoid, weight="weight"):
            for t, v in row.items():
                d[s, t] = v
        d[self.end, :] = self.world.shortest[self.end, :]
        d[:, self.end] = self.world.shortest[:, self.end]
        return d

    def leg(self, a: int, b: int) -> list[int]:
        """The shortest leg a -> b inside the walk space, both ends included ([a] when a == b)."""
        key = (a, b)
        if key not in self._legs:
            if a == b:
                self._legs[key] = [a]
            elif self.end in key:
                self._legs[key] = self.world.shortest_path(a, b)
            else:
                self._legs[key] = [int(v) for v in nx.dijkstra_path(self._avoid, a, b, weight="weight")]
        return self._legs[key]

    def join(self, stops: list[int]) -> list[int]:
        """The walk through ``stops`` in order, shortest legs between consecutive stops."""
        walk = [stops[0]]
        for a, b in zip(stops[:-1], stops[1:]):
            walk.extend(self.leg(a, b)[1:])
        return walk

    def random_walk(self, src: int, dst: int, budget: float, rng: np.random.Generator,
                    seen: Collection[int] = ()) -> list[int] | None:
        """A random walk src -> dst within ``budget`` [m] that stops at its first arrival at dst.

        Each step picks uniformly among the feasible neighbours (those from which dst stays
        reachable in the walk space), preferring vertices the walk has not visited and putting
        off dst until nothing else fits: the constrained exploration of the RL planner, walked
        to the end of the budget. ``seen``: vertices counted as visited from the start (a detour
        that should avoid the rest of its walk); they change which neighbours are preferred, not
        how a step is drawn. None when no step fits and src != dst.
        """
        nbrs, el, dist = self.world.neighbours, self.world.edge_length, self.dist
        walk, visited, left = [src], {src, *seen}, budget + BUDGET_EPS
        while True:
            u = walk[-1]
            valid = [a for a in nbrs[u] if (a != self.end or a == dst) and el[(u, a)] + dist[a, dst] <= left]
            if not valid:
                return walk if u == dst else None
            others = [a for a in valid if a != dst]
            pool = [a for a in others if a not in visited] or others or valid
            a = int(pool[rng.integers(len(pool))])
            left -= el[(u, a)]
            walk.append(a)
            visited.add(a)
            if a == dst:
                return walk

    def problem_walk(self, rng: np.random.Generator) -> list[int]:
        """A random walk v_s -> v_t within the problem's budget, as ``random_walk`` draws it. One
        exists for every problem ``Problem`` accepted (v_t within the budget of v_s)."""
        p = self.problem
        walk = self.random_walk(p.start, p.end, p.budget, rng)
        if walk is None:
            raise ValueError(f"no walk {p.start} -> {p.end} fits the budget {p.budget:g} m")
        return walk

    def mutate(self, walk: tuple[int, ...], budget: float, rng: np.random.Generator,
               fresh: bool = False) -> tuple[int, ...]:
        """The GA's mutation: a random sub-walk walk[i..j] (i < j drawn uniformly) replaced by a
        random walk walk[i] -> walk[j] (``random_walk``) within what the rest of the walk leaves
        of ``budget``; the walk itself when no such detour exists. ``walk`` has 2 vertices or more.
        ``fresh``: the detour prefers vertices the rest of the walk (walk[:i], walk[j + 1:]) does not
        visit, as well as those it has not visited itself; the GA's own detour (``fresh`` False)
        avoids only its own. A vertex sampled twice adds little MI, so a fresh detour is worth
        more. The sub-walk is drawn as without it, and each step of the detour is one draw among
        its preferred neighbours either way."""
        cost = self.world.check_path
        i, j = sorted(int(x) for x in rng.choice(len(walk), size=2, replace=False))
        left = budget - (cost(list(walk)) - cost(list(walk[i : j + 1])))
        seen = {*walk[:i], *walk[j + 1 :]} if fresh else ()
        detour = self.random_walk(walk[i], walk[j], left, rng, seen)
        return walk if detour is None else walk[:i] + tuple(detour) + walk[j + 1 :]

    def shift(self, walk: tuple[int, ...], budget: float, rng: np.random.Generator,
              fresh: bool = False) -> tuple[int, ...]:
        """Budget moved from one part of the walk to another: a random sub-walk walk[i..j] (i < j
        drawn uniformly) cut to the shortest leg walk[i] -> walk[j] (``leg``; a loop, walk[i] ==
        walk[j], cut out), then ``mutate`` of the shorter walk, whose detour may spend what the cut
        freed. ``mutate`` alone replaces one sub-walk by a detour of at most its own length plus the
        slack, so a walk that spends its whole budget can only trade a part for one of the same
        length; this move saves in one place and spends in another. The walk itself when the cut
        leaves fewer than 2 vertices (a whole tour) or no detour exists. ``walk`` has 2 vertices or more.
        ``fresh``: as ``mutate``'s."""
        i, j = sorted(int(x) for x in rng.choice(len(walk), size=2, replace=False))
        cut = walk[:i] + tuple(self.leg(walk[i], walk[j])) + walk[j + 1 :]
        return walk if len(cut) < 2 else self.mutate(cut, budget, rng, fresh)
