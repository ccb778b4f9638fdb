"""RL planner variants on the paper's configurations: runs kept in the repository, and their summary.

    python benchmarks/rl_variants.py run --world area_two --end 0 --budgets 120 130 --seeds 0 1 2 --set go_explore=0
    python benchmarks/rl_variants.py summary                     # every kept run, grouped by configuration and options
    python benchmarks/rl_variants.py summary --world area_two --json
    python benchmarks/rl_variants.py reclimb --set polish_fresh=true polish_distinct=true polish_anneal=0.05 \
        --of polish_fresh=false polish_distinct=false polish_anneal=0   # the v2 defaults' runs, today's climb
    python benchmarks/rl_variants.py reclimb --set polish_shift=0.5 --of   # the defaults' own runs (derived ones never)
    python benchmarks/rl_variants.py table                       # the paper's comparison table of the kept runs
    python benchmarks/rl_variants.py compare --rerun benchmarks/runs/rerun_amd_epyc   # kept runs planned again
    python benchmarks/rl_variants.py versus --world area_two --runs benchmarks/runs/rerun_amd_epyc --set imitate_elites=1 \
        go_explore=0 go_explore_from=archive go_explore_min_steps=0 polish_share=0 polish_from=best   # the v1 defaults
                                                                 # one variant against the best baseline, per configuration

A run is a cell of ``robot-ipp bench paper`` (the same ``run_cell``: ``run_planner("rl", problem,
np.random.default_rng(seed), make_options("rl", episodes=N, **options))`` with the paper's N for
the world, one torch thread per worker) whose options add the ``--set`` values to the defaults (a
value given at its default is left out, so the cell is the defaults' own; the kept runs of the v1
defaults name all six of ``RLOptions.V1``).
Each finished run is written at once to ``--out``/cells (default ``benchmarks/runs``, which is
committed, so the figures quoted in the README for RL options can be checked: the walk of every
run is kept and ``tests/test_kept_runs.py`` recomputes its MI); a run already there is read back,
not recomputed. Ctrl-C keeps every finished run.

``polish`` and ``reclimb`` derive cells from kept runs without training again: ``polish`` climbs a
run's answer on top of its effort; ``reclimb`` replays a run's climb (the last part of its effort,
``polish_share``) from its kept start walks with other climb-only options (``CLIMB_ONLY``), which a
full run of those options would give too (the training and the climb's generator are the same).
A derived cell names the run it is derived from (``derived_from``).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from robot_ipp.bench import paper
from robot_ipp.errors import UserError, one_line_exit
from robot_ipp.planners import RUN_ONLY_OPTIONS, beyond_defaults, climb_on_top, make_options, options_fingerprint
from robot_ipp.planners.local_search import ClimbRule

DEFAULT_OUT = Path(__file__).resolve().parent / "runs"
CONFIG = ("world", "start", "end", "budget")


def parse_set(items: list[str]) -> dict:
    """``key=value`` pairs, each value JSON (2, 0.3, true, "best") or else a plain string."""
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise UserError(f"--set takes key=value (e.g. go_explore=2), got '{item}'")
        try:
            out[key] = json.loads(value)
        except ValueError:
            out[key] = value
    return out


def check_variant(world: str, options: dict) -> None:
    """A UserError unless ``world`` is one of the paper's and each key of ``options`` an RL option
    ``--set`` can change."""
    full = paper.PROFILES["full"]
    if world not in full.rl_episodes:
        raise UserError(f"unknown world '{world}'; the paper's configurations are on {', '.join(full.rl_episodes)}")
    from robot_ipp.planners.rl import RLOptions

    names = {f for f in RLOptions.__dataclass_fields__}
    for key in options:
        if key not in names or key in RUN_ONLY_OPTIONS | {"episodes"}:
            raise UserError(f"'{key}' is not an RL option --set can change; see RLOptions in robot_ipp/planners/rl.py")


def make_cells(world: str, ends: list[int], budgets: list[float], seeds: list[int], options: dict) -> list[dict]:
    """The cells of one variant: the paper's effort for ``world``, the defaults plus ``options``."""
    from robot_ipp.planners.rl import check_options

    check_variant(world, options)
    options = climb_on_top(options)  # as the CLI: --set polish alone climbs on top of the episodes
    opts = beyond_defaults("rl", {"episodes": paper.PROFILES["full"].rl_episodes[world], **options})
    check_options(make_options("rl", **opts))  # bad values: one line before any run starts
    defaults = options_fingerprint("rl", **opts)
    return [{"world": world, "start": 0, "end": int(end), "budget": float(budget), "planner": "rl", "seed": int(seed),
             "options": opts, "defaults": defaults}
            for end in ends for budget in budgets for seed in seeds]


def kept_runs(out: Path) -> list[dict]:
    """Every RL run saved in ``out``/cells (unreadable files are skipped: they are rerun; the
    baselines' runs kept beside them, for ``robot-ipp bench paper --out``, are not RL variants)."""
    rows = []
    for f in sorted((out / "cells").glob("*.json")):
        try:
            row = json.loads(f.read_text())
        except (OSError, ValueError):
            continue
        if isinstance(row, dict) and "mi" in row and row.get("planner") == "rl":
            rows.append(row)
    return rows


def summarise(rows: list[dict]) -> list[dict]:
    """One entry per (configuration, options): seeds, MI per seed, mean and sample std."""
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        key = tuple(r[k] for k in CONFIG) + (json.dumps(r["options"], sort_keys=True),)
        groups.setdefault(key, []).append(r)
    out = []
    for key, got in sorted(groups.items(), key=lambda kv: (kv[0][:4], len(json.loads(kv[0][4])), kv[0][4])):  # defaults first
        got.sort(key=lambda r: r["seed"])
        mis = [r["mi"] for r in got]
        out.append({**dict(zip(CONFIG, key[:4])), "options": json.loads(key[4]), "seeds": [r["seed"] for r in got],
                    "mi": mis, "mean": float(np.mean(mis)), "std": float(np.std(mis, ddof=1)) if len(mis) > 1 else math.nan,
                    "wall_s": [round(r["wall_s"], 1) for r in got]})
    return out


def variant_options(options: dict) -> dict:
    """A cell's RL options beyond the defaults, its effort (episodes) aside: what ``--set`` gives."""
    return {k: v for k, v in options.items() if k != "episodes"}


def options_label(options: dict) -> str:
    """The RL options beyond the defaults (episodes aside) as ``key=value`` words, or "(defaults)".
    Where fewer words say them as changes to earlier defaults, they are: to the v1 defaults
    (``RLOptions.V1``, the defaults the earliest runs were planned with), "(v1 defaults)", "v1 +
    imitate_elites=3"; to the v2 defaults (``RLOptions.V2``: the classic climb, 2026-12-18 to
    2026-12-24), "(v2 defaults)", "v2 + polish_shift=0.5"."""
    from robot_ipp.planners.rl import RLOptions

    given = variant_options(options)
    current, inert = RLOptions(), make_options("rl", **options).inert()  # inert: a climb's option in a run without one

    def beyond(ref: dict) -> dict:
        value = {k: given.get(k, getattr(current, k)) for k in ref if k not in inert}  # what the reference names
        others = {k: v for k, v in given.items() if k not in ref and k not in inert}
        return {**others, **{k: v for k, v in value.items() if v != ref[k]}}

    def words(d: dict) -> str:
        return " ".join(f"{k}={json.dumps(v)}" for k, v in sorted(d.items()))

    today = beyond({})
    labels = [(len(today), 0, words(today) or "(defaults)")]
    for rank, (name, ref) in enumerate((("v1", RLOptions.V1), ("v2", RLOptions.V2)), start=1):
        if any(k not in inert for k in ref):  # a reference whose options all are inert says nothing
            changes = beyond(ref)
            labels.append((len(changes), rank, f"{name} + {words(changes)}" if changes else f"({name} defaults)"))
    return min(labels)[2]


def label_width(entries: list[dict], least: int) -> int:
    """A column wide enough for every entry's options label (and at least ``least``)."""
    return max([least] + [len(options_label(e["options"])) for e in entries])


def print_summary(entries: list[dict]) -> None:
    w = label_width(entries, 34)
    print(f"{'configuration':>18} {'options (beyond the defaults)':<{w}} {'n':>2} {'mean ± std':>18}  MI per seed")
    for e in entries:
        label = options_label(e["options"])
        std = "" if math.isnan(e["std"]) else f" ± {e['std']:.4f}"
        print(f"{e['world']:>9} <{e['start']},{e['end']},{e['budget']:g}> {label:<{w}} {len(e['mi']):2d} "
              f"{e['mean']:>9.4f}{std:<9}  " + " ".join(f"s{s}:{m:.4f}" for s, m in zip(e["seeds"], e["mi"])))


def cmd_run(args) -> None:
    cells = make_cells(args.world, args.end, args.budgets, args.seeds, parse_set(args.set))
    out = Path(args.out)
    todo = len(cells) - len(paper.read_back(out, cells))
    print(f"{len(cells)} runs, {todo} to compute with {args.workers} workers; kept in {out}/cells", flush=True)
    from tqdm import tqdm

    bar = tqdm(total=len(cells), unit="run", dynamic_ncols=True, desc="rl variants")

    def done(row: dict, computed: bool) -> None:
        bar.update(1)
        bar.write(f"{'ran ' if computed else 'kept'} <{row['start']},{row['end']},{row['budget']:g}> seed {row['seed']}: "
                  f"MI {row['mi']:.4f} in {row['wall_s']:.0f} s")

    try:
        rows = paper.sweep(out, cells, args.workers, on_done=done)
    finally:
        bar.close()
    print_summary(summarise(rows))


def polished_cell(row: dict, trials: int) -> dict:
    """The cell of the kept run ``row`` with ``polish=trials`` added to its options, from the best walk
    alone (``polished`` climbs the kept answer)."""
    return make_cells(row["world"], [row["end"]], [row["budget"]], [row["seed"]],
                      {**variant_options(row["options"]), "polish": trials, "polish_from": "best"})[0]


def polished(row: dict, trials: int, model) -> dict:
    """The cell ``row`` would be with ``polish=trials``: the same training (``polish`` draws from a
    generator spawned from the run's at its start, and starts once training has ended), so the
    answer is ``hill_climb`` of the kept walk with that generator (``tests/test_rl.py`` checks this
    equality on a full run). Marked ``derived_from`` the kept run's cell."""
    import time

    from robot_ipp.planners import Problem
    from robot_ipp.planners.local_search import hill_climb

    cell = polished_cell(row, trials)
    t0 = time.perf_counter()
    climb = hill_climb(Problem(model, row["start"], row["end"], row["budget"]), row["path"],
                       np.random.default_rng(row["seed"]).spawn(1)[0], trials,
                       rule=make_options("rl", **cell["options"]).climb_rule())
    return {**cell, "mi": climb.mi, "cost": model.world.check_path(climb.path),
            "wall_s": row["wall_s"] + time.perf_counter() - t0, "path": climb.path, "complete": True,
            "effort": row["effort"] + trials, "derived_from": paper.cell_id(row)}  # walks: its trials on top


def cmd_polish(args) -> None:
    from robot_ipp.reward import RewardModel
    from robot_ipp.world import load_world, write_json_atomic

    out, models, only = Path(args.out), {}, beyond_defaults("rl", parse_set(args.set)) if args.set is not None else None
    for row in kept_runs(out):
        ran = make_options("rl", **row["options"])  # its options with the defaults: a run that climbed already
        if ran.polish or ran.polish_share or (args.seeds and row["seed"] not in args.seeds):  # is not derived from
            continue
        if (args.world and row["world"] != args.world) or \
                (only is not None and variant_options(row["options"]) != only):
            continue
        cell = polished_cell(row, args.trials)
        target = out / "cells" / f"{paper.cell_id(cell)}.json"
        if paper.read_cell(target, cell):  # derived before: not climbed again
            continue
        if row["world"] not in models:
            models[row["world"]] = RewardModel.for_world(load_world(row["world"]), "paper")
        new = polished(row, args.trials, models[row["world"]])
        write_json_atomic(target, new)
        print(f"<{row['start']},{row['end']},{row['budget']:g}> seed {row['seed']} {paper.cell_id(row)}: "
              f"{row['mi']:.4f} -> {new['mi']:.4f}", flush=True)


class ReplayMismatch(UserError):
    """A kept run's climb, replayed here, does not end at its kept walk (another kind of processor)."""


CLIMB_ONLY = tuple(sorted(f"polish_{name}" for name in ClimbRule._fields))
"""RL options that change only the climb once training has ended (``rl.CLIMB_RULE_OPTIONS``, one per
field of ``ClimbRule``): not the training, nor the walks the climb starts from, nor its number of trials"""


def reclimbed_cell(row: dict, changes: dict) -> dict:
    """The cell of the kept run ``row`` with the climb-only ``changes`` to its options (its effort kept)."""
    from robot_ipp.planners.rl import check_options

    options = beyond_defaults("rl", {**row["options"], **changes})
    check_options(make_options("rl", **options))
    return {**{k: row[k] for k in ("world", "start", "end", "budget", "planner", "seed")},
            "options": options, "defaults": options_fingerprint("rl", **options)}


def reclimbed(row: dict, changes: dict, model) -> dict:
    """The cell the kept run ``row`` (one that climbed) would be with the climb-only ``changes``:
    the same training, so the same walks to climb from (``row["polish"]["start_walks"]``) and the
    same trials, and the climb's generator spawned from the run's at its start, so its answer is
    ``climb_each`` of those walks with the new options (``tests/test_rl.py`` checks this equality on
    full runs). The kept climb is replayed first and must end at the kept walk (one line otherwise).
    ``wall_s`` is the kept run's with its climb's time replaced by the new climb's, both timed here;
    the training's figures (``best_at``, ``cpu``, ...) are the kept run's. Marked ``derived_from``."""
    import time

    from robot_ipp.planners import Problem
    from robot_ipp.planners.rl import climb_each

    problem, kept = Problem(model, row["start"], row["end"], row["budget"]), row["polish"]

    def climb(options: dict) -> tuple[list, int, float]:
        t0 = time.perf_counter()
        climbs = climb_each(problem, kept["start_walks"], np.random.default_rng(row["seed"]).spawn(1)[0],
                            kept["trials"], rule=make_options("rl", **options).climb_rule())
        return climbs, max(range(len(climbs)), key=lambda i: climbs[i].mi), time.perf_counter() - t0

    again, won, again_s = climb(row["options"])
    if again[won].path != row["path"]:
        raise ReplayMismatch(f"{paper.cell_id(row)}: its climb replayed here ends at {again[won].mi:.6f} nats, not at its "
                             f"kept walk ({row['mi']:.6f}); a cell cannot be derived from it (it was planned on "
                             f"{row.get('cpu', '?')}, torch {row.get('torch_cpu', '?')}: on another kind of processor a "
                             "near-tie can fall the other way; OPENBLAS_CORETYPE=Haswell may bring an AVX-512 one back to "
                             "AVX2's rounding)")
    cell = reclimbed_cell(row, changes)
    climbs, won, climb_s = climb(cell["options"])
    path = climbs[won].path
    polish = {"trials": kept["trials"], "mi_before": kept["mi_before"], "won": won, "start_walks": kept["start_walks"],
              "starts": [[f0, c.mi] for (f0, _), c in zip(kept["starts"], climbs)]}
    return {**{k: row[k] for k in ("cpu", "versions", "best_at", "torch_cpu") if k in row}, **cell,
            "mi": climbs[won].mi, "cost": model.world.check_path(path), "wall_s": row["wall_s"] - again_s + climb_s,
            "path": path, "complete": True, "effort": row["effort"], "polish": polish, "climb_s": climb_s,
            "derived_from": paper.cell_id(row)}


def cmd_reclimb(args) -> None:
    from robot_ipp.reward import RewardModel
    from robot_ipp.world import load_world, write_json_atomic

    changes = parse_set(args.set)
    if not changes or any(k not in CLIMB_ONLY for k in changes):
        raise UserError(f"reclimb changes only the climb: --set one or more of {', '.join(CLIMB_ONLY)} (got "
                        f"{' '.join(args.set) or 'nothing'}); other options need runs of their own (run --set)")
    out, models, refused = Path(args.out), {}, []
    only = beyond_defaults("rl", parse_set(args.of)) if args.of is not None else None
    for row in kept_runs(out):
        if "start_walks" not in row.get("polish", {}) or "derived_from" in row or \
                (args.world and row["world"] != args.world) or (args.seeds and row["seed"] not in args.seeds) or \
                (only is not None and variant_options(row["options"]) != only):
            continue
        cell = reclimbed_cell(row, changes)
        target = out / "cells" / f"{paper.cell_id(cell)}.json"
        if target.stem == paper.cell_id(row) or paper.read_cell(target, cell):  # no change, or derived before
            continue
        if row["world"] not in models:
            models[row["world"]] = RewardModel.for_world(load_world(row["world"]), "paper")
        try:
            new = reclimbed(row, changes, models[row["world"]])
        except ReplayMismatch as e:  # its climb does not replay here: say so, derive the others
            refused.append(paper.cell_id(row))
            print(f"skipped {e}", flush=True)
            continue
        write_json_atomic(target, new)
        print(f"<{row['start']},{row['end']},{row['budget']:g}> seed {row['seed']} {paper.cell_id(row)}: "
              f"{row['mi']:.4f} -> {new['mi']:.4f} ({new['climb_s']:.1f} s)", flush=True)
    if refused:
        raise UserError(f"{len(refused)} run(s) not derived, their climbs not replaying to their walks here "
                        f"({', '.join(refused)}; see above); the others are written")


def kept_summary(out: Path) -> dict:
    """``bench paper``'s summary of the kept runs of its own cells: the RL defaults and the
    baselines at the paper's effort, whatever seeds of them are kept."""
    rows = paper.saved_rows(out, paper.PROFILES["full"])
    if not rows:
        raise UserError(f"no kept run of the paper's comparison in {out}/cells")
    return paper.summarise(rows)


def kept_table(summary: dict) -> str:
    """The paper's comparison table (``bench paper``'s markdown) of ``kept_summary``."""
    return paper.markdown_table(summary, "The paper's comparison, from the kept runs")


def cmd_table(args) -> None:
    print(kept_table(kept_summary(Path(args.out))), end="")


def compare(kept: Path, rerun: Path) -> list[dict]:
    """Each RL run of ``rerun``/cells that is also kept in ``kept``/cells (the same cell, planned
    again, e.g. on another machine), grouped by configuration and options: per seed the kept and
    the rerun MI and whether the walk is the same."""
    mine = {paper.cell_id(r): r for r in kept_runs(kept)}
    pairs = [(mine[paper.cell_id(r)], r) for r in kept_runs(rerun) if paper.cell_id(r) in mine]
    if not pairs:
        raise UserError(f"no run in {rerun}/cells is also kept in {kept}/cells")
    out = []
    for e in summarise([b for _, b in pairs]):
        got = sorted(((a, b) for a, b in pairs if all(b[k] == e[k] for k in CONFIG) and b["options"] == e["options"]),
                     key=lambda ab: ab[1]["seed"])
        out.append({**{k: e[k] for k in (*CONFIG, "options", "seeds")}, "kept": [a["mi"] for a, _ in got],
                    "rerun": [b["mi"] for _, b in got], "same_walk": [a["path"] == b["path"] for a, b in got],
                    "cpu": sorted({str(b.get("cpu", "?")) for _, b in got})})
    return out


def cmd_compare(args) -> None:
    entries = compare(Path(args.out), Path(args.rerun))
    w = label_width(entries, 30)
    print(f"{'configuration':>18} {'options (beyond the defaults)':<{w}} {'n':>2} {'kept mean':>10} {'rerun mean':>10}  "
          "same walk  kept/rerun MI per seed")
    for e in entries:
        label = options_label(e["options"])
        print(f"{e['world']:>9} <{e['start']},{e['end']},{e['budget']:g}> {label:<{w}} {len(e['seeds']):2d} "
              f"{np.mean(e['kept']):10.4f} {np.mean(e['rerun']):10.4f}  {sum(e['same_walk']):>3} of {len(e['seeds']):<3} "
              + " ".join(f"s{s}:{a:.4f}/{b:.4f}" for s, a, b in zip(e["seeds"], e["kept"], e["rerun"])))
    same = sum(sum(e["same_walk"]) for e in entries)
    print(f"same walk in {same} of {sum(len(e['seeds']) for e in entries)} runs; rerun on "
          + ", ".join(sorted({c for e in entries for c in e["cpu"]})))


def cmd_summary(args) -> None:
    rows = [r for r in kept_runs(Path(args.out)) if args.world is None or r["world"] == args.world]
    entries = summarise(rows)
    if args.json:
        print(json.dumps(entries))
    else:
        print_summary(entries)


def versus(summary: dict, rows: list[dict], world: str, options: dict) -> list[dict]:
    """Per configuration of ``world`` where the RL variant ``options`` (beyond the defaults) has
    runs in ``rows``: its MI per seed, mean and std, the best baseline of ``summary`` (every planner
    but RL, by mean), the gap to it and, where the variant's mean is below it, ``paper.loss_test``'s
    words for the shortfall."""
    label = options_label(options)
    mine = [r for r in rows if r["world"] == world and options_label(r["options"]) == label]
    if not mine:
        raise UserError(f"no kept run of {world} with options {label} in that folder; "
                        "see `rl_variants.py summary` for the options kept")
    out = []
    for e in summarise(mine):
        cells = {**summary.get(tuple(e[k] for k in CONFIG), {}), "rl": e}  # the variant in the defaults' place
        best = paper.best_baseline(cells)
        if best is None:
            raise UserError(f"no baseline kept for {world} <{e['start']},{e['end']},{e['budget']:g}>; "
                            "plan them with `robot-ipp bench paper --planners greedy rg ga --out DIR`")
        ref = cells[best]
        at_or_above = "rl" in paper.best_planners(cells)
        out.append({**e, "best": best, "best_mean": ref["mean"], "best_std": ref["std"], "best_n": ref["n"],
                    "gap_pct": 100 * (e["mean"] - ref["mean"]) / ref["mean"],
                    "at_or_above": at_or_above,
                    "test": "" if at_or_above else paper.loss_test(e["mi"], ref["values"])})
    return out


def gap_words(pct: float) -> str:
    """A gap in per cent to two decimals, "0.00 %" for one that rounds to zero (no "-0.00")."""
    return "0.00 %" if round(pct, 2) == 0 else f"{pct:+.2f} %"


def versus_table(entries: list[dict]) -> str:
    """``versus``'s entries as a markdown table and a count of the configurations at or above the
    best baseline (all, and those with the paper's five seeds)."""
    seeds = paper.PROFILES["full"].seeds
    lines = ["| configuration | seeds | MI per seed | mean ± std | best baseline (mean ± std, runs) | against it |",
             "|---|---|---|---:|---|---|"]
    for e in entries:
        kind = "tour" if e["end"] == e["start"] else "non-tour"
        std = "" if math.isnan(e["std"]) else f" ± {e['std']:.4f}"
        ref = f"{e['best']} {e['best_mean']:.4f}" + (f" ± {e['best_std']:.4f}" if e["best_n"] > 1 else "") + f" ({e['best_n']})"
        mean = f"{e['mean']:.4f}{std}"
        lines.append(f"| {e['world']} {e['budget']:g} m {kind} | {' '.join(map(str, e['seeds']))} | "
                     + ", ".join(f"{m:.4f}" for m in e["mi"]) + f" | {f'**{mean}**' if e['at_or_above'] else mean} | "
                     f"{ref if e['at_or_above'] else f'**{ref}**'} | {gap_words(e['gap_pct'])}"
                     + (f" ({e['test']})" if e["test"] else "") + " |")
    full = [e for e in entries if len(e["seeds"]) >= seeds]
    lines += ["", f"At or above the best baseline's mean in {sum(e['at_or_above'] for e in entries)} of {len(entries)} "
              f"configurations; with all {seeds} seeds kept, in {sum(e['at_or_above'] for e in full)} of {len(full)}."]
    return "\n".join(lines) + "\n"


def cmd_versus(args) -> None:
    options = parse_set(args.set)
    check_variant(args.world, options)
    rows = kept_runs(Path(args.runs or args.out))
    print(versus_table(versus(kept_summary(Path(args.out)), rows, args.world, options)), end="")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="what", required=True)
    r = sub.add_parser("run", help="run (or read back) one variant on some configurations and seeds")
    r.add_argument("--world", required=True)
    r.add_argument("--end", type=int, nargs="+", required=True, help="v_t (v_s = 0): 0 for tours")
    r.add_argument("--budgets", type=float, nargs="+", required=True)
    r.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    r.add_argument("--set", nargs="*", default=[], help="RL options beyond the defaults, key=value")
    r.add_argument("--workers", type=int, default=2)
    r.add_argument("--out", default=str(DEFAULT_OUT))
    q = sub.add_parser("polish", help="derive each kept run's polish=TRIALS cell from its walk (no retraining)")
    q.add_argument("--trials", type=int, required=True)
    q.add_argument("--seeds", type=int, nargs="*", default=[])
    q.add_argument("--world", default=None, help="only this world's runs")
    q.add_argument("--set", nargs="*", default=None, metavar="KEY=VALUE",
                   help="only the runs of exactly these options beyond the defaults (--set alone: the defaults')")
    q.add_argument("--out", default=str(DEFAULT_OUT))
    e = sub.add_parser("reclimb", help="derive each kept run's cell with other climb-only options from its start "
                       "walks (no retraining)")
    e.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE", help=f"climb-only options: {', '.join(CLIMB_ONLY)}")
    e.add_argument("--of", nargs="*", default=None, metavar="KEY=VALUE",
                   help="only the runs of these options beyond the defaults (none: the defaults' runs)")
    e.add_argument("--seeds", type=int, nargs="*", default=[])
    e.add_argument("--world", default=None, help="only this world's runs")
    e.add_argument("--out", default=str(DEFAULT_OUT))
    t = sub.add_parser("table", help="the paper's comparison table of the kept runs (RL defaults and baselines)")
    t.add_argument("--out", default=str(DEFAULT_OUT))
    s = sub.add_parser("summary", help="every kept run, grouped by configuration and options")
    s.add_argument("--world", default=None)
    s.add_argument("--out", default=str(DEFAULT_OUT))
    s.add_argument("--json", action="store_true")
    c = sub.add_parser("compare", help="the kept runs against the same cells planned again (e.g. on another machine)")
    c.add_argument("--rerun", required=True, help="the folder the cells were planned again into (run --out DIR)")
    c.add_argument("--out", default=str(DEFAULT_OUT))
    v = sub.add_parser("versus", help="one RL variant's kept runs against the best baseline, per configuration")
    v.add_argument("--world", required=True)
    v.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                   help="the variant: exactly these options beyond the defaults (none: the defaults)")
    v.add_argument("--runs", default=None, help="the folder of the variant's runs (default: --out)")
    v.add_argument("--out", default=str(DEFAULT_OUT), help="the folder of the baselines' runs")
    args = ap.parse_args(argv)
    with one_line_exit("rl_variants", "interrupted; finished runs are kept"):
        {"run": cmd_run, "polish": cmd_polish, "reclimb": cmd_reclimb, "table": cmd_table, "summary": cmd_summary,
         "compare": cmd_compare, "versus": cmd_versus}[args.what](args)


if __name__ == "__main__":
    main()
