"""Step rewards per second: direct formula vs incremental evaluator, on both paper worlds.

A step reward is r = f(P + [a]) - f(P) along a random walk that stays within the budget and can
still reach the terminal vertex (the walks planners make). The direct evaluator recomputes
f(P + [a]) from scratch (f(P) is reused from the step before); the incremental one appends the
step's samples to the running factorisation (one evaluator per start vertex, rewound between
walks, as the planners use it).

    python benchmarks/reward.py [--walks 20] [--seed 0]
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np

from robot_ipp.reward import RewardModel
from robot_ipp.world import load_world

CASES = [("area_one", 0, 0, 50.0), ("area_two", 0, 0, 140.0)]


def feasible_walk(world, start, end, budget, rng):
    """A random walk from start that ends at end within budget (the constrained exploration)."""
    path, cost = [start], 0.0
    while True:
        u = path[-1]
        opts = [v for v in world.neighbours[u] if cost + world.edge_length[(u, v)] + world.shortest[v, end] <= budget + 1e-9]
        if not opts or (u == end and len(path) > 1):
            return path
        v = int(rng.choice(opts))
        path.append(v)
        cost += world.edge_length[(u, v)]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--walks", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    print(f"machine: {platform.processor() or platform.machine()}, python {platform.python_version()}")
    print(f"{'world':10} {'budget':>7} {'steps':>6} {'max |A|':>8} {'direct /s':>10} {'incr. /s':>10} {'speed-up':>9} {'max rel err':>12}")
    for name, s, t, b in CASES:
        world = load_world(name)
        model = RewardModel.for_world(world, "paper")
        rng = np.random.default_rng(args.seed)
        walks = [feasible_walk(world, s, t, b, rng) for _ in range(args.walks)]
        steps = sum(len(w) - 1 for w in walks)
        max_a = max(len(model.samples(w)) for w in walks) + len(world.pilot)

        t0 = time.perf_counter()
        direct = []
        for w in walks:
            prev = model.f_direct(w[:1])
            for i in range(2, len(w) + 1):
                cur = model.f_direct(w[:i])
                direct.append(cur - prev)
                prev = cur
        t_direct = time.perf_counter() - t0

        t0 = time.perf_counter()
        incr: list[float] = []
        ev = model.evaluator(s)  # built once per start, rewound per walk, as planners use it
        root = ev.mark()
        for w in walks:
            ev.rewind(root)
            incr.extend(ev.step(v) for v in w[1:])
        t_incr = time.perf_counter() - t0

        err = np.max(np.abs(np.array(direct) - np.array(incr)) / np.maximum(np.abs(direct), 1e-12))
        print(f"{name:10} {b:7.0f} {steps:6d} {max_a:8d} {steps / t_direct:10.0f} {steps / t_incr:10.0f} "
              f"{t_direct / t_incr:8.1f}x {err:12.1e}")


if __name__ == "__main__":
    main()
