"""Zero-shot, then a climb: how close does local search from one policy's walk get to the RL
planner trained per configuration, and for how many trials?

    python benchmarks/policy_climb.py                 # the README's table (4000 trials, seeds 0-4)
    python benchmarks/policy_climb.py --worlds area_one --trials 1000 --seeds 0 1

Needs the policies of ``robot-ipp bench policy`` (``--bench-policy``, its results folder, default
``benchmarks/results/policy``; the policy of each world is the file that command trains there, of
its full profile and ``--seed``) and the kept RL runs of the comparison table (``--reference``,
default ``benchmarks/runs``; their mean per configuration is the 100 %, as in ``bench policy``). For each world and each of the paper's 10
configurations of it, and for each ``--seeds`` generator, it runs the policy planner with
``polish=T`` (``run_planner("policy", ...)``, the planner's own code: the zero-shot rollout, then
``local_search.hill_climb`` from its walk) and reads the MI after each of ``--at`` trials from the
climb's accepted steps, so one climb of T trials gives every point. It prints a markdown table
(mean over seeds, as a share of the RL mean, and how many seeds reach it) and the climb's mean
wall time against the kept RL runs' mean wall time, and draws the curves (``--png``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent


def mi_after(steps: list, before: float, k: int) -> float:
    """The climb's MI once ``k`` trials have run: its last accepted step before trial ``k``."""
    f = before
    for trial, value in steps:
        if trial >= k:
            break
        f = value
    return f


def run_one(cell: dict) -> dict:
    from robot_ipp.bench.paper import paper_model
    from robot_ipp.planners import Problem, make_options, run_planner

    problem = Problem(paper_model(cell["world"]), cell["start"], cell["end"], cell["budget"])
    res = run_planner("policy", problem, np.random.default_rng(cell["seed"]),
                      make_options("policy", init_from=cell["policy"], polish=cell["trials"]))
    climb = res.extra["polish"]
    return {**cell, "zero_shot": climb["mi_before"], "mi": res.mi, "climb_s": res.extra["climb_s"],
            "at": {k: mi_after(climb["steps"], climb["mi_before"], k) for k in cell["at"]}}


def main(argv: list[str] | None = None) -> int:
    from robot_ipp.bench import paper
    from robot_ipp.bench.policy import PROFILES, make_cells, rl_reference
    from robot_ipp.bench.runner import check_workers, run_cells
    from robot_ipp.errors import UserError, one_line_exit

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bench-policy", type=Path, default=ROOT / "results" / "policy",
                    help="the results folder of `robot-ipp bench policy` (its policies/ are used)")
    ap.add_argument("--seed", type=int, default=0, help="the --seed of that bench policy run")
    ap.add_argument("--reference", type=Path, default=ROOT / "runs")
    ap.add_argument("--worlds", nargs="+", choices=paper.WORLDS, default=list(paper.WORLDS))
    ap.add_argument("--trials", type=int, default=4000)
    ap.add_argument("--at", type=int, nargs="+", default=[0, 250, 500, 1000, 2000, 4000])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--png", type=Path, default=ROOT / "results" / "policy_climb.png")
    args = ap.parse_args(argv)
    with one_line_exit("policy_climb", "interrupted; nothing written"):
        if args.trials < 1 or min(args.seeds) < 0 or len(set(args.seeds)) < len(args.seeds):
            raise UserError("--trials must be >= 1 and --seeds distinct non-negative integers")
        if not all(0 <= k <= args.trials for k in args.at):
            raise UserError(f"--at must be trial counts from 0 to --trials ({args.trials}), got {args.at}")
        at = sorted(set(args.at) | {0, args.trials})
        check_workers(args.workers)
        profile = PROFILES["full"]
        try:
            ref = rl_reference(args.reference, profile)
        except UserError:
            ref = {}
        rl_rows = paper.read_back(args.reference, paper.make_cells(profile.configs, paper.WORLDS, planners=("rl",)))
        trains, configs = make_cells(profile, tuple(args.worlds), args.seed, args.bench_policy)
        missing = [f"{c['world']} {c['start']}->{c['end']} B{c['budget']:g}" for c in configs if paper.config_key(c) not in ref]
        if missing:
            raise UserError(f"--reference {args.reference} has no RL run of the current defaults for {len(missing)} of "
                            f"the configurations ({missing[0]}, ...); give the folder of the comparison table's runs")
        for t in trains:
            if not Path(t["_out"]).is_file():
                raise UserError(f"no policy {t['_out']}; run `robot-ipp bench policy --worlds {t['world']} --out "
                                f"{args.bench_policy}` first (or give --bench-policy its folder)")
            print(f"policy of {t['world']}: {t['_out']}", file=sys.stderr)
        cells = [{"world": c["world"], "start": c["start"], "end": c["end"], "budget": c["budget"], "seed": seed,
                  "trials": args.trials, "at": at, "policy": c["_policy"]} for c in configs for seed in args.seeds]
        from tqdm import tqdm

        rows = []
        with tqdm(total=len(cells), unit="climb", desc="policy climb", file=sys.stderr) as bar:
            for _, row in run_cells(run_one, cells, args.workers):
                rows.append(row)
                bar.update(1)

    from robot_ipp.plots import plot_policy_climb

    head = " | ".join("zero-shot" if k == 0 else f"{k} trials" for k in at)
    print(f"| world | v_s → v_t | B [m] | RL mean | {head} | seeds ≥ RL mean | climb [s] | RL run [s] |")
    print("|---|---|---:|---:|" + "---:|" * len(at) + "---:|---:|---:|")
    curves: dict[str, dict] = {}
    shares: dict[int, list[float]] = {k: [] for k in at}
    for key in sorted({paper.config_key(r) for r in rows}):
        w, s, t, b = key
        rs = [r for r in rows if paper.config_key(r) == key]
        target = ref[key]
        pct = [100 * np.mean([r["at"][k] for r in rs]) / target for k in at]
        for k, v in zip(at, pct):
            shares[k].append(v)
        reached = sum(r["mi"] >= target - 1e-9 for r in rs)
        rl_s = np.mean([r["wall_s"] for r in rl_rows if paper.config_key(r) == key])
        print(f"| {w} | {s} → {t} | {b:g} | {target:.4f} | " + " | ".join(f"{v:.1f} %" for v in pct)
              + f" | {reached}/{len(rs)} | {np.mean([r['climb_s'] for r in rs]):.1f} | {rl_s:.0f} |")
        curves.setdefault(w, {})[f"{'tour' if s == t else 'to ' + str(t)} {b:g} m"] = (at, pct)
    print("\nmean share of the RL result over the configurations: "
          + ", ".join(f"{k} trials {np.mean(v):.1f} %" for k, v in shares.items()))
    print(f"wrote {plot_policy_climb(curves, args.png)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
