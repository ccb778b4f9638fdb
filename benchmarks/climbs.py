"""Is one long climb worth more than several short ones? The question behind ``polish_from``.

    python benchmarks/climbs.py                       # the README's figures (4000 trials, 1 vs 4 climbs)
    python benchmarks/climbs.py --trials 2000 --climbs 1 2 4 --seeds 100 101 102
    python benchmarks/climbs.py --spread --seeds 100 101 102 103 104 105   # the climb's own luck
    python benchmarks/climbs.py --spread --seeds 100 101 --shifts 0 0.5       # the same, with and without shifts

``RLOptions.polish_from="elites"`` shares ``polish``'s trials among the best walks of up to three
basins, so each climb gets a third of them. That is only worth it if a climb of T/k trials keeps
most of the gain of one of T. This takes the kept walks of area_two's 10000-episode runs with
``imitate_elites=3 go_explore=2 go_explore_from=elites`` and no climb (seeds 0-1,
``benchmarks/runs/rerun_amd_epyc``, 12 walks on 10 configurations; their options name the climb's
v1 values, ``polish_share=0 polish_from=best``) and, for each climb count k and each climbing seed, runs k climbs
of T/k trials from the same walk (``rl.climb_each``, the planner's own code, one generator drawn
in turn) and reports the mean and median gain of the best climb over the walk's MI [nats], and
the wall time. Every walk is climbed from its own kept answer, so the comparison holds the start
fixed: it measures the climbs, not the training.

``--spread`` asks how much of a run's answer is the climb's luck. A run with
``polish_from="elites"`` keeps the walks its climb started from (``"polish"``), and the climb's
generator is spawned from the run's seed before training (``rl.climb_generator``), so the climb
can be replayed offline from the cell alone. For each such run of area_two (``SPREAD_PATTERN``: the
RL runs of the defaults kept in ``benchmarks/runs/cells``), this replays the run's own climb and
says whether it gives the kept answer (``replay_note``): exactly, on the kind of processor that ran
it; on another, e.g. one with AVX-512, numpy rounds the last bits differently, so the same walk's
MI differs by about 1e-14 relative, and where a near-tie falls the other way the climb ends
elsewhere (2 of 100 kept climbs there). Then it climbs the same starts with the same trials
with each ``--seeds`` generator instead: the training is held fixed and only the climb's draws
change. ``--shifts`` climbs them with each of those ``polish_shift`` values (default: the run's
own), the same generators for each, so the climbs differ only in their moves.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent
WALKS = ROOT / "runs" / "rerun_amd_epyc" / "cells"
PATTERN = "area_two-*-episodes10000-polish_frombest-polish_share0-s[01].json"
SPREAD_WALKS = ROOT / "runs" / "cells"
SPREAD_PATTERN = "area_two-*-rl-episodes10000-s*.json"


def kept_walks(folder: Path, pattern: str = PATTERN) -> list[dict]:
    rows = [json.loads(f.read_text()) for f in sorted(folder.glob(pattern))]
    if not rows:
        from robot_ipp.errors import UserError

        raise UserError(f"no kept walks match {pattern} in {folder}; give --cells the folder of the kept runs' cells")
    return rows


def best_climb(model, row: dict, starts: list[list[int]], rng: np.random.Generator, trials: int,
               shift: float = 0.0) -> float:
    """The MI of the best of the climbs from ``starts`` (``rl.climb_each``: ``trials`` shared, all from
    ``rng``, ``shift`` of them shifts of budget) on ``row``'s configuration (``model``: area_two's
    reward model, ``paper`` kernel)."""
    from robot_ipp.planners import Problem
    from robot_ipp.planners.rl import climb_each

    problem = Problem(model, row["start"], row["end"], row["budget"])
    return max(c.mi for c in climb_each(problem, starts, rng, trials, shift=shift))


def own_shift(row: dict) -> float:
    """The ``polish_shift`` the kept run climbed with (its options with today's defaults)."""
    from robot_ipp.planners import make_options

    return make_options("rl", **row["options"]).polish_shift


def gains(model, rows: list[dict], trials: int, climbs: int, seeds: list[int]) -> tuple[list[float], float]:
    """The best climb's gain over each row's MI, for each row and seed, ``climbs`` climbs from the row's
    walk; and the wall time [s]."""
    out, t0 = [], time.perf_counter()
    for row in rows:
        for seed in seeds:
            out.append(best_climb(model, row, [row["path"]] * climbs, np.random.default_rng(seed), trials) - row["mi"])
    return out, time.perf_counter() - t0


def replayed_climbs(model, row: dict, seeds: list[int], shift: float | None = None) -> tuple[float, list[float]]:
    """The best climb's MI of the run's own climb, replayed from its kept starts with its own generator
    (and its own ``polish_shift``), and of the same starts and trials climbed with each of ``seeds``
    instead (``other_climbs``)."""
    from robot_ipp.planners.rl import climb_generator

    starts, trials = row["polish"]["start_walks"], row["polish"]["trials"]
    own = best_climb(model, row, starts, climb_generator(np.random.default_rng(row["seed"])), trials, own_shift(row))
    return own, other_climbs(model, row, seeds, shift)


def other_climbs(model, row: dict, seeds: list[int], shift: float | None = None) -> list[float]:
    """The best climb's MI from the run's kept starts with its trials, climbed with each of ``seeds``
    instead of its own generator, with ``polish_shift`` ``shift`` (None: the run's own)."""
    starts, trials = row["polish"]["start_walks"], row["polish"]["trials"]
    shift = own_shift(row) if shift is None else shift
    return [best_climb(model, row, starts, np.random.default_rng(s), trials, shift) for s in seeds]


def replay_note(own: float, answer: float) -> str:
    """Whether a replayed climb gave the run's answer: exactly (on the processor that ran it), to 1e-12
    relative (the same walk, another processor's rounding of its last bits: AVX-512 against AVX2), or not."""
    if own == answer:
        return "replays it exactly"
    if abs(own - answer) <= 1e-12 * abs(answer):
        return f"replays it to {abs(own - answer) / abs(answer):.0e} (this processor rounds the last bits differently)"
    return f"replay gives {own:.4f}, not the answer"


def spread(model, rows: list[dict], seeds: list[int], shifts: list[float] | None = None) -> None:
    """Print each run's answer, its replay, and the range of the other climbs (for each of ``shifts``,
    or with the run's own); then the mean range, and with ``shifts`` each one's mean over the runs."""
    ranges: list[float] = []
    means: dict[float | None, list[float]] = {}
    shift_arms: list[float | None] = [*shifts] if shifts else [None]
    for row in rows:
        own = None
        for shift in shift_arms:
            if own is None:
                own, others = replayed_climbs(model, row, seeds, shift)
            else:
                others = other_climbs(model, row, seeds, shift)
            ranges.append(max(others) - min(others))
            means.setdefault(shift, []).append(float(np.mean(others)))
            replay = replay_note(own, row["mi"])
            which = "" if shift is None else f" with polish_shift={shift:g}"
            print(f"<{row['start']},{row['end']},{row['budget']:g}> seed {row['seed']}: answer {row['mi']:.4f}, {replay}; "
                  f"{len(seeds)} other climbs{which} {min(others):.4f}-{max(others):.4f} (mean {np.mean(others):.4f})",
                  flush=True)
    print(f"{len(rows)} runs: the other climbs' range averages {np.mean(ranges):.4f} nats, "
          f"largest {max(ranges):.4f}", flush=True)
    if shifts:
        print("mean of the other climbs over the runs: " +
              ", ".join(f"polish_shift={s:g} {np.mean(m):.4f}" for s, m in means.items()), flush=True)


def main(argv=None) -> None:
    from robot_ipp.errors import UserError, one_line_exit

    ap = argparse.ArgumentParser(prog="climbs.py", description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=4000, help="trials in all, shared by the climbs")
    ap.add_argument("--climbs", type=int, nargs="+", default=[1, 4], help="climb counts to compare")
    ap.add_argument("--seeds", type=int, nargs="+", default=[100, 101], help="climbing seeds (each a generator)")
    ap.add_argument("--cells", default=None, help=f"the folder of the kept runs (default {WALKS.relative_to(ROOT.parent)}; "
                    f"with --spread {SPREAD_WALKS.relative_to(ROOT.parent)})")
    ap.add_argument("--pattern", default=None, help="the kept runs' file names (a glob; default: "
                    f"{PATTERN}, with --spread {SPREAD_PATTERN})")
    ap.add_argument("--shifts", type=float, nargs="+", default=None,
                    help="with --spread: climb with each of these polish_shift values (default: each run's own)")
    ap.add_argument("--spread", action="store_true",
                    help="replay each polish_from=elites run's climb, then climb its starts with each --seeds instead "
                         "(each run's own trials: --trials and --climbs do not apply)")
    args = ap.parse_args(argv)
    with one_line_exit("climbs.py", "interrupted; nothing is written"):
        if args.trials < 1 or any(k < 1 or k > args.trials for k in args.climbs):
            raise UserError(f"--trials must be >= 1 and each --climbs between 1 and --trials, got {args.trials} and "
                            f"{args.climbs}")
        from robot_ipp.reward import RewardModel
        from robot_ipp.world import load_world

        if args.shifts is not None and (not args.spread or any(not 0.0 <= s <= 1.0 for s in args.shifts)):
            raise UserError(f"--shifts goes with --spread, each in [0, 1] (a share of the trials), got {args.shifts}")
        rows = kept_walks(Path(args.cells or (SPREAD_WALKS if args.spread else WALKS)),
                          args.pattern or (SPREAD_PATTERN if args.spread else PATTERN))
        model = RewardModel.for_world(load_world("area_two"), "paper")
        if args.spread:
            spread(model, rows, args.seeds, args.shifts)
            return
        print(f"{len(rows)} kept walks, {args.trials} trials, climbing seeds {args.seeds}", flush=True)
        for k in args.climbs:
            g, wall = gains(model, rows, args.trials, k, args.seeds)
            print(f"{k} climb(s) of {args.trials // k}: mean gain {np.mean(g):.4f}, median {np.median(g):.4f}, "
                  f"best {max(g):.4f} nats ({len(g)} climbs from kept walks, {wall:.0f} s)", flush=True)


if __name__ == "__main__":
    main()
