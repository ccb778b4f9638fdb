"""Diagnosis, not a planner feature: why does RL never reach GA's best basin on one configuration?

    python benchmarks/probe_basin.py run --arm control --seed 0 --log control-s0.jsonl.gz \
        --set go_explore=0 go_explore_from=archive go_explore_min_steps=0 imitate_elites=1 polish_from=best polish_share=0
    python benchmarks/probe_basin.py run --arm seeded --seed 0 --log seeded-s0.jsonl.gz --set ...   # the same v1 --set
    python benchmarks/probe_basin.py report benchmarks/runs/probe_basin/*.jsonl.gz           # JSON per log
    python benchmarks/probe_basin.py report --table benchmarks/runs/probe_basin/*.jsonl.gz   # the README's table

The configuration is area_two <0, 60, 120> (the paper's effort, 10 000 episodes). The kept logs
were planned with the v1 defaults (``RLOptions.V1``; their names and result rows give the options as
changes to today's defaults, as kept cells do), some with options on top.
GA's two best kept walks there (seeds 1 and 2, ``benchmarks/runs/cells``: 30.1067, 30.1958) go
east from vertex 14 zig-zagging across the corridor's three rows all the way through 52-54 and
leave the west end (29, 30) out; every kept RL walk there (29.69-29.92, 42 vertices) spends
part of the budget on a detour west to 29 and 30 and none zig-zags through all of 52-54.
Two arms of one seed answer two questions:

- ``control``: the options as given (``--set``, on today's defaults). Every valid episode's walk and every greedy rollout is
  logged, so the report says how close exploration ever comes to GA's basin (the Jaccard
  distance of vertex sets, as ``Elites`` measures basins) and how well it scores there.
- ``seeded``: the same, but GA's best walk is the run's incumbent from the first episode, so
  self-imitation replays it every ``imitate_every`` episodes from the start (GA's answer is
  imported: this arm is a probe only). If the greedy rollout then follows GA's walk, the
  Q-network can hold that basin and the miss is one of exploration; if it drifts off, the network
  cannot represent it. Its final answer is at least GA's by construction; what matters is
  whether the run improves on it and where its greedy rollouts go.

The log is JSON lines: {"kind": "episode"|"greedy", "episodes", "f", "valid", "path"} (episodes:
those finished before the row's round), then one "result" row; gzip-compressed when its name ends
in .gz. The logs quoted in the README are kept in ``benchmarks/runs/probe_basin``.
"""

from __future__ import annotations

import argparse
import gzip
import json
import os
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent
CELLS = ROOT / "runs" / "cells"
WORLD, START, END, BUDGET = "area_two", 0, 60, 120.0
GA_CELLS = [CELLS / f"{WORLD}-{START}-{END}-B{BUDGET:g}-ga-generations100-s{s}.json" for s in (1, 2)]
RL_CELL = CELLS / (f"{WORLD}-{START}-{END}-B{BUDGET:g}-rl-episodes10000-go_explore0-go_explore_fromarchive-"
                  "go_explore_min_steps0-imitate_elites1-polish_frombest-polish_share0-s1.json")
"""a kept RL walk there of the v1 defaults (29.9214, 42 vertices), the reference for "RL's usual basin"."""
STRIP = {52, 53, 54, 55, 56}
"""row three east of x = 28 m: GA's zig-zag walks cross it; no kept RL walk crosses all of 52-54."""
NEAR = 0.2
"""a walk within this Jaccard distance of either of GA's walks is in GA's basin (the report's default)."""


def kept_walk(path: Path) -> tuple[float, list[int]]:
    row = json.loads(path.read_text())
    return float(row["mi"]), list(row["path"])


def open_log(path: Path, mode: str, gz: bool):
    """A probe's log opened as text ("r" or "w"), gzip-compressed when ``gz``."""
    return gzip.open(path, mode + "t") if gz else open(path, mode)


def probe(arm: str, seed: int, log: Path, episodes: int | None = None, model=None, options: dict | None = None):
    """One run of ``arm`` ("control" or "seeded"), logged to ``log`` (written whole at the end: an
    interrupted run leaves only ``log``.part). options: RL options besides the defaults (as
    ``rl_variants.py run --set``). Returns the planner's result. The planner's functions are
    wrapped for the run only and restored afterwards."""
    from robot_ipp.bench import paper
    from robot_ipp.planners import Problem, make_options, rl, run_planner
    from robot_ipp.reward import RewardModel
    from robot_ipp.world import load_world

    model = model or RewardModel.for_world(load_world(WORLD), "paper")
    problem = Problem(model, START, END, BUDGET)
    ga_mi, ga_path = max(kept_walk(p) for p in GA_CELLS)
    holder: dict = {}
    part = log.with_name(log.name + ".part")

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
        st = holder["st"]
        row = {"kind": "greedy", "episodes": st.episodes, "f": f, "valid": valid, "path": path}
        if st.elites is not None:  # the basins imitated (imitate_elites > 1), before this rollout's offer
            row["elites"] = [[e, p] for e, p in st.elites.walks]
        write(row)
        holder["greedy"] = valid  # plan_rl offers a valid rollout next: not an episode
        return valid, f, path

    def logged_offer(st, f, path):
        if holder.pop("greedy", False) is False:
            write({"kind": "episode", "episodes": st.episodes, "f": f, "valid": True, "path": list(path)})
        offer(st, f, path)

    n = episodes or paper.PROFILES["full"].rl_episodes[WORLD]
    with open_log(part, "w", log.suffix == ".gz") as out:
        # the probe's hooks, put back below
        rl.new_state, rl.greedy_rollout, rl.TrainState.offer = seeded_state, logged_rollout, logged_offer  # type: ignore[method-assign]
        try:
            res = run_planner("rl", problem, np.random.default_rng(seed),
                              make_options("rl", episodes=n, **(options or {})))
        finally:
            rl.new_state, rl.greedy_rollout, rl.TrainState.offer = new_state, rollout, offer  # type: ignore[method-assign]
        write({"kind": "result", "f": res.mi, "path": res.path, "wall_s": res.wall_s, "arm": arm, "seed": seed,
               "options": options or {}, "episodes": n, "trained": res.episodes,
               "seeded_with": ga_mi if arm == "seeded" else None})
    os.replace(part, log)
    return res


def cmd_run(args) -> None:
    from rl_variants import make_cells, parse_set  # this script's folder is on sys.path when it runs

    options = make_cells(WORLD, [END], [BUDGET], [args.seed], parse_set(args.set))[0]["options"]  # one line for a bad
    options.pop("episodes")  # option; as a cell names them (none at its default)
    res = probe(args.arm, args.seed, Path(args.log), args.episodes, options=options)
    print(f"{args.arm} seed {args.seed}: {res.mi:.4f} in {res.wall_s:.0f} s", flush=True)


def read_log(path: Path) -> list[dict]:
    """The rows of a log written by ``probe`` (gzip-compressed when its name ends in .gz)."""
    with open_log(path, "r", path.suffix == ".gz") as f:
        return [json.loads(line) for line in f if line.strip()]


def report(path: Path) -> dict:
    """What a log shows (see the module's docstring); each logged walk's distance to GA's basin is
    computed once, into its row's "dist"."""
    from robot_ipp.planners.rl import jaccard_distance

    rows = read_log(path)
    result = next((r for r in rows if r["kind"] == "result"), None)
    ga_walks = [kept_walk(p)[1] for p in GA_CELLS]
    ga = [set(w) for w in ga_walks]
    rl_walk = set(kept_walk(RL_CELL)[1])
    episodes = [r for r in rows if r["kind"] == "episode"]
    greedy = [r for r in rows if r["kind"] == "greedy"]

    def dist(p):
        verts = set(p)
        return min(jaccard_distance(verts, g) for g in ga)

    for r in episodes + greedy:
        r["dist"] = dist(r["path"])

    out = {"log": str(path), "arm": result and result["arm"], "seed": result and result["seed"],
           "options": result and result.get("options", {}),
           "final": result and result["f"],
           "final_dist_ga": result and dist(result["path"]), "episodes_logged": len(episodes),
           "greedy_rollouts": len(greedy)}
    for name, rs in (("episode", episodes), ("greedy", [r for r in greedy if r["valid"]])):
        if not rs:
            continue
        d = np.array([r["dist"] for r in rs])
        f = np.array([r["f"] for r in rs])
        strip = np.array([len(STRIP & set(r["path"])) for r in rs])
        out[name] = {"min_dist_ga": float(d.min()), "median_dist_ga": float(np.median(d)),
                     "median_dist_rl": float(np.median([jaccard_distance(set(r["path"]), rl_walk) for r in rs])),
                     "share_strip3": float(np.mean(strip >= 3)), "best_f": float(f.max()),
                     "best_f_within": {str(t): (float(f[d < t].max()) if (d < t).any() else None)
                                       for t in (0.1, NEAR, 0.3)}}
    if greedy:
        tail = greedy[len(greedy) // 2:]
        out["greedy_second_half"] = {"share_valid": float(np.mean([r["valid"] for r in tail])),
                                     "median_dist_ga": float(np.median([r["dist"] for r in tail])),
                                     "share_equal_ga": float(np.mean([r["path"] in ga_walks for r in tail])),
                                     "share_equal_final": result and float(np.mean([r["path"] == result["path"]
                                                                                     for r in tail])),
                                     "median_f": (float(np.median([r["f"] for r in tail if r["valid"]]))
                                                  if any(r["valid"] for r in tail) else None),
                                     "last": tail[-1]["f"], "last_dist_ga": tail[-1]["dist"]}
    if result is not None:
        found = [r for r in episodes + greedy if r["valid"] and r["path"] == result["path"]]
        out["final_first_found"] = min(((r["episodes"], r["kind"]) for r in found), default=None)
    out["blocks"] = blocks(episodes, [r for r in greedy if r["valid"]])
    incumbent, above = -np.inf, []  # walks near GA's basin that beat the run's best walk of their time
    for r in rows:
        if r["kind"] in ("episode", "greedy") and r["valid"]:
            if r["f"] > incumbent and r["dist"] < NEAR:
                above.append([r["episodes"], r["f"], incumbent])
            incumbent = max(incumbent, r["f"])
    out["near_above_incumbent"] = above if result is None or result.get("seeded_with") is None else None
    with_elites = [r for r in greedy if "elites" in r]
    if with_elites:  # imitate_elites > 1: did GA's basin ever hold one of the imitated places?
        near = [(r["episodes"], e) for r in with_elites for e, p in r["elites"] if dist(p) < NEAR]
        out["elites"] = {"snapshots": len(with_elites), "with_one_near_ga": len({ep for ep, _ in near}),
                         "best_near": max((e for _, e in near), default=None),
                         "first_near": min((ep for ep, _ in near), default=None)}
    return out


def blocks(episodes: list[dict], greedy: list[dict], size: int = 1000) -> list[dict]:
    """Per ``size`` episodes: valid episodes, how many came within ``NEAR`` of GA's basin and the
    best of those, and the valid greedy rollouts' median distance to it and best MI (rows carry
    their "dist", see ``report``)."""
    out = []
    last = max((r["episodes"] for r in episodes + greedy), default=0)
    starts = list(range(0, max(last, 1), size))  # the rollout after the last round joins the last block

    def inside(r: dict, lo: int) -> bool:
        return lo <= r["episodes"] and (r["episodes"] < lo + size or lo == starts[-1])

    for lo in starts:
        ep = [r for r in episodes if inside(r, lo)]
        gr = [r for r in greedy if inside(r, lo)]
        close = [r["f"] for r in ep if r["dist"] < NEAR]
        out.append({"from": lo, "valid": len(ep), "best_f": max((r["f"] for r in ep), default=None),
                    "near": len(close), "best_near": max(close, default=None),
                    "greedy_median_dist_ga": float(np.median([r["dist"] for r in gr])) if gr else None,
                    "greedy_best_f": max((r["f"] for r in gr), default=None)})
    return out


def table(reports: list[dict]) -> str:
    """The README's table of the probe: one row per log; options labelled as ``rl_variants.py`` does."""
    from rl_variants import options_label  # this script's folder is on sys.path when it runs

    lines = [f"| arm | options | seed | answer | valid walks | within {NEAR:g} of GA's basin | best of those | greedy "
             "rollouts' median distance, 2nd half | greedy in the basin from | answer first found at |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for out in reports:
        near = sum(b["near"] for b in out["blocks"])
        best = out.get("episode", {}).get("best_f_within", {}).get(str(NEAR))  # None: no valid episode
        found = out["final_first_found"]
        inside = next((b["from"] for b in out["blocks"] if (b["greedy_median_dist_ga"] or 1.0) < NEAR), None)
        opts = options_label(out["options"])
        lines.append(f"| {out['arm']} | {opts} | {out['seed']} | {out['final']:.4f} | {out['episodes_logged']} | "
                     f"{near} ({100 * near / out['episodes_logged']:.1f} %) | {'—' if best is None else f'{best:.4f}'} | "
                     f"{out.get('greedy_second_half', {}).get('median_dist_ga', float('nan')):.3f} | "
                     f"{'never' if inside is None else f'episodes {inside}-{inside + 999}'} | "
                     f"{'imported' if found is None else f'episode {found[0]} ({found[1]})'} |")
    return "\n".join(lines)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("--arm", choices=("control", "seeded"), required=True)
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--log", required=True)
    r.add_argument("--episodes", type=int, default=None, help="default: the paper's effort (a short run is a smoke test)")
    r.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE", help="RL options besides the defaults")
    q = sub.add_parser("report")
    q.add_argument("logs", nargs="+")
    q.add_argument("--table", action="store_true", help="one markdown row per log (the README's table)")
    args = p.parse_args(argv)
    from robot_ipp.errors import UserError, one_line_exit

    with one_line_exit("probe_basin", "interrupted; the run's log is left as LOG.part"):
        if args.cmd == "run":
            for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):  # one thread, as a bench worker
                os.environ.setdefault(var, "1")  # before torch is imported (by the planner, in probe)
            try:
                cmd_run(args)
            except OSError as e:  # the log unwritable
                raise UserError(str(e)) from None
            return
        try:
            reports = [report(Path(log)) for log in args.logs]
        except OSError as e:  # a log missing
            raise UserError(str(e)) from None
        except (ValueError, KeyError, TypeError) as e:  # a file that is not a probe's log
            raise UserError(f"not a probe's log ({type(e).__name__}: {e}); give one written by "
                            "'probe_basin.py run'") from None
        if args.table:
            print(table(reports))
        else:
            for out in reports:
                print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
