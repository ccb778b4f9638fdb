"""Diagnosis, not a planner feature: why does RL never reach GA's best basin on one configuration?

    python benchmarks/probe_basin.py run --arm control --seed 0 --log /tmp/exp/control.jsonl
    python benchmarks/probe_basin.py run --arm seeded  --seed 0 --log /tmp/exp/seeded.jsonl
    python benchmarks/probe_basin.py report /tmp/exp/control.jsonl /tmp/exp/seeded.jsonl

The configuration is area_two <0, 60, 120> (the paper's effort, 10 000 episodes, RL's defaults).
GA's two best kept walks there (seeds 1 and 2, ``benchmarks/runs/cells``) zig-zag across the
corridor's three rows; no kept RL walk does. Two arms of one seed answer two questions:

- ``control``: the defaults as they are. Every valid episode's walk and every greedy rollout is
  logged, so the report says how close exploration ever comes to GA's basin (the Jaccard
  distance of vertex sets, as ``Elites`` measures basins) and how well it scores there.
- ``seeded``: the same, but GA's best walk is the run's incumbent from the first episode, so
  self-imitation replays it every ``imitate_every`` episodes from the start (GA's answer is
  imported: this arm is a probe only). If the greedy rollout then follows GA's walk, the
  Q-network can hold that basin and the miss is one of exploration; if it drifts off, the network
  cannot represent it. Its final answer is at least GA's by construction; what matters is
  whether the run improves on it and where its greedy rollouts go.

The log is JSON lines: {"kind": "episode"|"greedy", "episodes", "f", "valid", "path"}.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent
CELLS = ROOT / "runs" / "cells"
WORLD, START, END, BUDGET = "area_two", 0, 60, 120.0
GA_CELLS = [CELLS / f"{WORLD}-{START}-{END}-B{BUDGET:g}-ga-generations100-s{s}.json" for s in (1, 2)]
RL_CELL = CELLS / f"{WORLD}-{START}-{END}-B{BUDGET:g}-rl-episodes10000-s1.json"
STRIP = {52, 53, 54, 55, 56}
"""row three east of x = 28 m: GA's zig-zag walks cross it, every kept RL walk leaves it out."""


def kept_walk(path: Path) -> tuple[float, list[int]]:
    row = json.loads(path.read_text())
    return float(row["mi"]), list(row["path"])


def jaccard(a: list[int], b: list[int]) -> float:
    sa, sb = set(a), set(b)
    return 1.0 - len(sa & sb) / len(sa | sb)


def probe(arm: str, seed: int, log: Path, episodes: int | None = None, model=None):
    """One run of ``arm`` ("control" or "seeded"), logged to ``log`` (written whole at the end: an
    interrupted run leaves only ``log``.part). Returns the planner's result. The planner's
    functions are wrapped for the run only and restored afterwards."""
    from robot_ipp.bench import paper
    from robot_ipp.planners import Problem, make_options, rl, run_planner
    from robot_ipp.reward import RewardModel
    from robot_ipp.world import load_world

    model = model or RewardModel.for_world(load_world(WORLD), "paper")
    problem = Problem(model, START, END, BUDGET)
    ga_mi, ga_path = max(kept_walk(p) for p in GA_CELLS)
    holder: dict = {}
    part = log.with_name(log.name + ".part")
    out = open(part, "w")

    def write(row: dict) -> None:
        out.write(json.dumps(row) + "\n")

    new_state, rollout, offer = rl.new_state, rl.greedy_rollout, rl.TrainState.offer

    def seeded_state(*a, **k):
        st = new_state(*a, **k)
        holder["st"] = st
        if arm == "seeded":
            offer(st, ga_mi, ga_path)
        return st

    def logged_rollout(*a, **k):
        valid, f, path = rollout(*a, **k)
        write({"kind": "greedy", "episodes": holder["st"].episodes, "f": f, "valid": valid, "path": path})
        holder["greedy"] = valid  # plan_rl offers a valid rollout next: not an episode
        return valid, f, path

    def logged_offer(st, f, path):
        if holder.pop("greedy", False) is False:
            write({"kind": "episode", "episodes": st.episodes, "f": f, "valid": True, "path": list(path)})
        offer(st, f, path)

    rl.new_state, rl.greedy_rollout, rl.TrainState.offer = seeded_state, logged_rollout, logged_offer
    try:
        n = episodes or paper.PROFILES["full"].rl_episodes[WORLD]
        res = run_planner("rl", problem, np.random.default_rng(seed), make_options("rl", episodes=n))
    except BaseException:
        out.close()
        raise
    finally:
        rl.new_state, rl.greedy_rollout, rl.TrainState.offer = new_state, rollout, offer
    write({"kind": "result", "f": res.mi, "path": res.path, "wall_s": res.wall_s, "arm": arm, "seed": seed,
           "episodes": n, "seeded_with": ga_mi if arm == "seeded" else None})
    out.close()
    os.replace(part, log)
    return res


def cmd_run(args) -> None:
    res = probe(args.arm, args.seed, Path(args.log), args.episodes)
    print(f"{args.arm} seed {args.seed}: {res.mi:.4f} in {res.wall_s:.0f} s", flush=True)


def report(path: Path) -> dict:
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    result = next((r for r in rows if r["kind"] == "result"), None)
    ga = [kept_walk(p)[1] for p in GA_CELLS]
    rl_walk = kept_walk(RL_CELL)[1]
    episodes = [r for r in rows if r["kind"] == "episode"]
    greedy = [r for r in rows if r["kind"] == "greedy"]

    def dist(p):
        return min(jaccard(p, g) for g in ga)

    out = {"log": str(path), "arm": result and result["arm"], "final": result and result["f"],
           "final_dist_ga": result and dist(result["path"]), "episodes_logged": len(episodes),
           "greedy_rollouts": len(greedy)}
    for name, rs in (("episode", episodes), ("greedy", [r for r in greedy if r["valid"]])):
        if not rs:
            continue
        d = np.array([dist(r["path"]) for r in rs])
        f = np.array([r["f"] for r in rs])
        strip = np.array([len(STRIP & set(r["path"])) for r in rs])
        out[name] = {"min_dist_ga": float(d.min()), "median_dist_ga": float(np.median(d)),
                     "median_dist_rl": float(np.median([jaccard(r["path"], rl_walk) for r in rs])),
                     "share_strip3": float(np.mean(strip >= 3)), "best_f": float(f.max()),
                     "best_f_within": {str(t): (float(f[d < t].max()) if (d < t).any() else None)
                                       for t in (0.1, 0.2, 0.3)}}
    if greedy:
        tail = greedy[len(greedy) // 2:]
        out["greedy_second_half"] = {"share_valid": float(np.mean([r["valid"] for r in tail])),
                                     "median_dist_ga": float(np.median([dist(r["path"]) for r in tail])),
                                     "share_equal_ga": float(np.mean([r["path"] in ga for r in tail])),
                                     "share_equal_final": result and float(np.mean([r["path"] == result["path"]
                                                                                     for r in tail])),
                                     "median_f": (float(np.median([r["f"] for r in tail if r["valid"]]))
                                                  if any(r["valid"] for r in tail) else None),
                                     "last": tail[-1]["f"], "last_dist_ga": dist(tail[-1]["path"])}
    if result is not None:
        found = [r for r in episodes + greedy if r["valid"] and r["path"] == result["path"]]
        out["final_first_found"] = min(((r["episodes"], r["kind"]) for r in found), default=None)
    return out


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("--arm", choices=("control", "seeded"), required=True)
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--log", required=True)
    r.add_argument("--episodes", type=int, default=None, help="default: the paper's effort (a short run is a smoke test)")
    q = sub.add_parser("report")
    q.add_argument("logs", nargs="+")
    args = p.parse_args(argv)
    if args.cmd == "run":
        for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):  # one thread, as a bench worker
            os.environ.setdefault(var, "1")  # before torch is imported (by the planner, in probe)
        cmd_run(args)
    else:
        for log in args.logs:
            print(json.dumps(report(Path(log)), indent=1))


if __name__ == "__main__":
    sys.exit(main())
