"""RL planner benchmarks: speed (episodes per second) and optimality against brute force.

    python benchmarks/rl.py speed                 # area_one effort 5000 (3000 episodes + 2000 trials), area_two 10000 (B = 140)
    python benchmarks/rl.py optimality            # area_one, tour 0->0 and 0->26, B = 30, 35, 40, 5 seeds
    python benchmarks/rl.py optimality --budgets 30 35 --seeds 3 --out /tmp/opt

optimality runs (and reads back) the cells of ``robot-ipp bench paper`` in ``--out``.

Targets (2-core CPU): area_one an effort of 5000 (the paper's episodes; the defaults train 60 % of
it and climb the rest) < 3 min, area_two 10000 < 15 min; the RL answer equals the brute-force
optimum in every seed.
"""

from __future__ import annotations

import argparse
import json
import platform
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from robot_ipp.bench import paper
from robot_ipp.planners import Problem, make_options, run_planner
from robot_ipp.reward import RewardModel
from robot_ipp.world import load_world


def speed(args):
    print(f"machine: {platform.machine()}, {torch.get_num_threads()} torch threads, torch {torch.__version__}")
    print(f"{'world':9} {'config':>14} {'effort':>7} {'trained':>8} {'climbed':>8} {'wall [s]':>9} {'climb [s]':>9} "
          f"{'effort/s':>9} {'updates':>8} {'env steps':>10} {'best MI':>9}")
    for name, start, end, budget, effort in (("area_one", 0, 0, 50.0, 5000), ("area_two", 0, 0, 140.0, 10000)):
        if args.world and name != args.world:
            continue
        model = RewardModel.for_world(load_world(name), "paper")
        res = run_planner("rl", Problem(model, start, end, budget), np.random.default_rng(0), make_options("rl", episodes=effort))
        spent = res.effort or 0  # RL reports its effort
        trained = res.episodes or 0
        print(f"{name:9} {f'<{start},{end},{budget:g}>':>14} {spent:7d} {trained:8d} {spent - trained:8d} "
              f"{res.wall_s:9.1f} {res.extra.get('climb_s', 0.0):9.1f} {spent / res.wall_s:9.1f} "
              f"{res.extra['updates']:8d} {res.extra['env_steps']:10d} "
              f"{res.mi:9.4f}", flush=True)


def optimality(args):
    """The paper sweep's cells for area_one, RL and brute force, B in ``--budgets``: read back from
    ``--out`` when that folder already holds them (``robot-ipp bench paper`` writes the same cells),
    computed (``--workers`` in parallel) and saved there otherwise."""
    full = paper.PROFILES["full"]
    prof = replace(full, budgets={"area_one": tuple(args.budgets)}, seeds=args.seeds,
                   rl_episodes={**full.rl_episodes, "area_one": args.episodes},
                   brute_budgets={"area_one": max(args.budgets)})
    cells = paper.make_cells(prof, ("area_one",), planners=("rl", "brute"))
    out = Path(args.out)
    rows = paper.sweep(out, cells, args.workers)
    by: dict[tuple, dict[str, list[dict]]] = {}
    for r in rows:
        by.setdefault((r["end"], r["budget"]), {}).setdefault(r["planner"], []).append(r)
    print(f"results: {out}/cells; {len(rows)} runs")
    print(f"{'config':>12} {'brute MI':>10} {'walks':>9} {'brute [s]':>9} {'RL MI per seed':>44} {'RL [s]':>7} {'optimal':>8}")
    table = []
    for (end, budget), got in sorted(by.items()):
        brute = got["brute"][0]
        rl = sorted(got["rl"], key=lambda r: r["seed"])
        mis = [r["mi"] for r in rl]
        hits = sum(abs(m - brute["mi"]) <= 1e-9 * brute["mi"] for m in mis)
        note = "" if brute["complete"] else " (brute force stopped at its cap: not the optimum)"
        print(f"{f'<0,{end},{budget:g}>':>12} {brute['mi']:10.4f} {brute['effort']:9d} {brute['wall_s']:9.1f} "
              f"{' '.join(f'{m:.4f}' for m in mis):>44} {np.mean([r['wall_s'] for r in rl]):7.1f} "
              f"{hits}/{len(mis)}{note}", flush=True)
        table.append({"end": end, "budget": budget, "brute": brute["mi"], "complete": brute["complete"], "rl": mis,
                      "optimal": hits})
    if args.json:
        print(json.dumps(table))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="what", required=True)
    s = sub.add_parser("speed")
    s.add_argument("--world", choices=("area_one", "area_two"), default=None)
    o = sub.add_parser("optimality")
    o.add_argument("--budgets", type=float, nargs="+", default=[30, 35, 40])
    o.add_argument("--seeds", type=int, default=5)
    o.add_argument("--episodes", type=int, default=5000)
    o.add_argument("--workers", type=int, default=2)
    o.add_argument("--out", default="benchmarks/results/paper", help="the cell folder (shared with bench paper)")
    o.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    speed(args) if args.what == "speed" else optimality(args)


if __name__ == "__main__":
    main()
