"""Is one long climb worth more than several short ones? The question behind ``polish_from``.

    python benchmarks/climbs.py                       # the README's figures (4000 trials, 1 vs 4 climbs)
    python benchmarks/climbs.py --trials 2000 --climbs 1 2 4 --seeds 100 101 102
    python benchmarks/climbs.py --spread --seeds 100 101 102 103 104 105   # the climb's own luck
    python benchmarks/climbs.py --spread --seeds 100 101 --shifts 0 0.5       # the same, with and without shifts
    python benchmarks/climbs.py --spread --seeds 200 --rules classic polish_anneal=0   # today's runs: two other rules
    python benchmarks/climbs.py --spread --seeds 200 --rules classic polish_fresh=true,polish_distinct=true,polish_anneal=0.05 \
        --pattern 'area_two-*-rl-episodes10000-polish_anneal0-polish_distinctFalse-polish_freshFalse-s*.json'
                                                      # the v2 defaults' runs: their classic climb against today's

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
own), the same generators for each, so the climbs differ only in their moves; ``--rules`` likewise
with each rule (``classic``, the climb before 2026-12-24, or the run's own with some climb-only
options changed), and counts the runs where each is above and below the first.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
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
               rule=None) -> float:
    """The MI of the best of the climbs from ``starts`` (``rl.climb_each``: ``trials`` shared, all from
    ``rng``, each moving by ``rule``, a ``local_search.ClimbRule``; None: the classic climb) on
    ``row``'s configuration (``model``: area_two's reward model, ``paper`` kernel)."""
    from robot_ipp.planners import Problem
    from robot_ipp.planners.local_search import CLASSIC
    from robot_ipp.planners.rl import climb_each

    problem = Problem(model, row["start"], row["end"], row["budget"])
    return max(c.mi for c in climb_each(problem, starts, rng, trials, rule=rule or CLASSIC))


def own_rule(row: dict, shift: float | None = None):
    """The climb's rule the kept run climbed with (its options with today's defaults), with
    ``polish_shift`` ``shift`` instead where given."""
    from robot_ipp.planners import make_options

    rule = make_options("rl", **row["options"]).climb_rule()
    return rule if shift is None else rule._replace(shift=shift)


def gains(model, rows: list[dict], trials: int, climbs: int, seeds: list[int]) -> tuple[list[float], float]:
    """The best climb's gain over each row's MI, for each row and seed, ``climbs`` climbs from the row's
    walk; and the wall time [s]."""
    out, t0 = [], time.perf_counter()
    for row in rows:
        for seed in seeds:
            out.append(best_climb(model, row, [row["path"]] * climbs, np.random.default_rng(seed), trials) - row["mi"])
    return out, time.perf_counter() - t0


def replayed_climbs(model, row: dict, seeds: list[int], shift: float | None = None,
                    rule=None) -> tuple[float, list[float]]:
    """The best climb's MI of the run's own climb, replayed from its kept starts with its own generator
    (and its own rule), and of the same starts and trials climbed with each of ``seeds`` instead
    (``other_climbs``, with ``shift`` or ``rule``)."""
    from robot_ipp.planners.rl import climb_generator

    starts, trials = row["polish"]["start_walks"], row["polish"]["trials"]
    own = best_climb(model, row, starts, climb_generator(np.random.default_rng(row["seed"])), trials, own_rule(row))
    return own, other_climbs(model, row, seeds, shift, rule)


def other_climbs(model, row: dict, seeds: list[int], shift: float | None = None, rule=None) -> list[float]:
    """The best climb's MI from the run's kept starts with its trials, climbed with each of ``seeds``
    instead of its own generator, with ``polish_shift`` ``shift`` (None: the run's own), or with the
    ``ClimbRule`` ``rule`` where given."""
    starts, trials = row["polish"]["start_walks"], row["polish"]["trials"]
    rule = rule if rule is not None else own_rule(row, shift)
    return [best_climb(model, row, starts, np.random.default_rng(s), trials, rule) for s in seeds]


def parse_rule(text: str):
    """A ``--rules`` arm: ``classic`` (``local_search.CLASSIC``) or ``key=value,...`` of the climb-only
    options (``polish_fresh=false,polish_anneal=0``), each replacing the run's own value: a function
    of the kept row to the ``ClimbRule`` it climbs with."""
    from robot_ipp.errors import UserError
    from robot_ipp.planners.local_search import CLASSIC, ClimbRule

    if text == "classic":
        return lambda row: CLASSIC
    changes = {}
    for item in text.split(","):
        key, sep, value = item.partition("=")
        name = key.removeprefix("polish_")
        if not sep or not key.startswith("polish_") or name not in ClimbRule._fields:
            raise UserError(f"--rules takes 'classic' or key=value,... of {', '.join('polish_' + f for f in ClimbRule._fields)}"
                            f", got '{item}'")
        try:
            parsed = json.loads(value)
        except ValueError:
            parsed = None
        want = type(getattr(CLASSIC, name))
        if want is bool and not isinstance(parsed, bool) or \
                want is float and (isinstance(parsed, bool) or not isinstance(parsed, (int, float))):
            raise UserError(f"--rules: {key} takes {'true or false' if want is bool else 'a number'}, got '{value}'")
        changes[name] = want(parsed)
    from robot_ipp.planners import make_options
    from robot_ipp.planners.rl import check_options

    check_options(make_options("rl", episodes=10, **{f"polish_{k}": v for k, v in changes.items()}))  # bad values
    return lambda row: own_rule(row)._replace(**changes)


def replay_note(own: float, answer: float) -> str:
    """Whether a replayed climb gave the run's answer: exactly (on the processor that ran it), to 1e-12
    relative (the same walk, another processor's rounding of its last bits: AVX-512 against AVX2), or not."""
    if own == answer:
        return "replays it exactly"
    if abs(own - answer) <= 1e-12 * abs(answer):
        return f"replays it to {abs(own - answer) / abs(answer):.0e} (this processor rounds the last bits differently)"
    return f"replay gives {own:.4f}, not the answer"


def spread(model, rows: list[dict], seeds: list[int], arms: list[tuple[str, Callable]] | None = None) -> None:
    """Print each run's answer, its replay, and the range of the other climbs, for each arm (a label
    and a function of the kept row to the ``ClimbRule`` it climbs with: ``--shifts``' and ``--rules``'
    arms, ``climb_arms``), or with the run's own rule; then the mean range, and with arms each one's
    mean over the runs and the runs where it is above and below the first."""
    ranges: list[float] = []
    means: dict[str, list[float]] = {}
    for row in rows:
        own = None
        for label, rule_of in arms or [("", own_rule)]:
            if own is None:
                own, others = replayed_climbs(model, row, seeds, rule=rule_of(row))
            else:
                others = other_climbs(model, row, seeds, rule=rule_of(row))
            ranges.append(max(others) - min(others))
            means.setdefault(label, []).append(float(np.mean(others)))
            replay = replay_note(own, row["mi"])
            which = f" with {label}" if label else ""
            print(f"<{row['start']},{row['end']},{row['budget']:g}> seed {row['seed']}: answer {row['mi']:.4f}, {replay}; "
                  f"{len(seeds)} other climbs{which} {min(others):.4f}-{max(others):.4f} (mean {np.mean(others):.4f})",
                  flush=True)
    print(f"{len(rows)} runs: the other climbs' range averages {np.mean(ranges):.4f} nats, "
          f"largest {max(ranges):.4f}", flush=True)
    if arms:
        print("mean of the other climbs over the runs: " +
              ", ".join(f"{label} {np.mean(m):.4f}" for label, m in means.items()), flush=True)
        first = np.array(next(iter(means.values())))
        for label, m in list(means.items())[1:]:
            d = np.array(m) - first
            print(f"{label} against {arms[0][0]}: higher in {int((d > 1e-9).sum())} runs, lower in "
                  f"{int((d < -1e-9).sum())}, {d.mean():+.4f} nats on average", flush=True)


def climb_arms(shifts: list[float] | None, rules: list[str] | None) -> list[tuple[str, Callable]] | None:
    """``spread``'s arms: one per ``--shifts`` value (the run's own rule with that ``polish_shift``)
    and one per ``--rules`` text (``parse_rule``, so a bad rule is one line before any climb); None
    without either (the run's own rule)."""
    arms = [(f"polish_shift={x:g}", lambda row, x=x: own_rule(row, x)) for x in shifts or ()]
    arms += [(text, parse_rule(text)) for text in rules or ()]
    return arms or None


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
    ap.add_argument("--rules", nargs="+", default=None,
                    help="with --spread: climb with each of these rules: 'classic' or key=value,... of the climb-only "
                         "options, e.g. polish_anneal=0 (default: each run's own)")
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
        if args.rules is not None and (not args.spread or args.shifts is not None):
            raise UserError("--rules goes with --spread, and not with --shifts (give polish_shift=S as a rule)")
        arms = climb_arms(args.shifts, args.rules)
        rows = kept_walks(Path(args.cells or (SPREAD_WALKS if args.spread else WALKS)),
                          args.pattern or (SPREAD_PATTERN if args.spread else PATTERN))
        model = RewardModel.for_world(load_world("area_two"), "paper")
        if args.spread:
            spread(model, rows, args.seeds, arms)
            return
        print(f"{len(rows)} kept walks, {args.trials} trials, climbing seeds {args.seeds}", flush=True)
        for k in args.climbs:
            g, wall = gains(model, rows, args.trials, k, args.seeds)
            print(f"{k} climb(s) of {args.trials // k}: mean gain {np.mean(g):.4f}, median {np.median(g):.4f}, "
                  f"best {max(g):.4f} nats ({len(g)} climbs from kept walks, {wall:.0f} s)", flush=True)


if __name__ == "__main__":
    main()
