"""The paper's comparison (Section V.C, Figs. 8, 9, 13): every planner on the 20 configurations.

Configurations: area_one, v_s = 0, tour (v_t = 0) and non-tour (v_t = 26), B in {30, ..., 50};
area_two, v_s = 0, tour and non-tour (v_t = 60), B in {100, ..., 140}; the ``paper`` kernel.
Equal effort as in the paper: RL 5000 episodes vs GA 100 x 50 walks on area_one, 10000 vs
100 x 100 on area_two, 5 seeds each; greedy and RG once (seed 0); brute force once with a time
cap (a capped run is a valid walk, marked incomplete, and not claimed as the optimum), on
area_one up to 40 m only: its run time grows 7-14x per 5 m (README), so 45 m would take hours,
and area_two's walks are out of reach of any cap (the paper's brute force also stopped at 40 m).

Outputs in the results folder: ``cells/*.json`` (one per finished run; a rerun reads them back),
``runs.csv``, ``table.md``, ``mi_vs_budget.png``, ``runtime.png`` and ``sweep.json``.
"""

from __future__ import annotations

import csv
import functools
import json
import math
import platform
import time
from collections.abc import Callable
from collections.abc import Set as AbstractSet
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from robot_ipp.bench.runner import check_workers, run_cells
from robot_ipp.errors import UserError
from robot_ipp.files import replacing, write_text
from robot_ipp.planners import options_fingerprint
from robot_ipp.world import write_json_atomic

if TYPE_CHECKING:
    from robot_ipp.reward import RewardModel

PLANNERS = ("rl", "ga", "greedy", "rg", "brute")
SEEDED = ("rl", "ga")  # run once per seed; the others once (seed 0)
WORLDS = ("area_one", "area_two")


@dataclass(frozen=True)
class Profile:
    """A sweep's size: configurations and effort per world."""

    name: str
    budgets: dict[str, tuple[float, ...]]
    ends: dict[str, tuple[int, int]]  # (tour v_t, non-tour v_t); v_s = 0
    rl_episodes: dict[str, int]
    ga_generations: dict[str, int]
    seeds: int
    brute_cap_s: float
    brute_budgets: dict[str, float]  # brute force runs up to this budget per world (and within the cap)


PROFILES = {
    "full": Profile("full", {"area_one": (30, 35, 40, 45, 50), "area_two": (100, 110, 120, 130, 140)},
                    {"area_one": (0, 26), "area_two": (0, 60)}, {"area_one": 5000, "area_two": 10000},
                    {"area_one": 50, "area_two": 100}, 5, 900.0, {"area_one": 40.0}),
    "quick": Profile("quick", {"area_one": (30, 35), "area_two": (100, 110)},
                     {"area_one": (0, 26), "area_two": (0, 60)}, {"area_one": 500, "area_two": 500},
                     {"area_one": 10, "area_two": 10}, 2, 60.0, {"area_one": 35.0}),
}


def make_cells(profile: Profile, worlds: tuple[str, ...] = WORLDS, seeds: int | None = None,
               planners: tuple[str, ...] = PLANNERS) -> list[dict]:
    """Every cell of the sweep: {world, start, end, budget, planner, seed, options, defaults}; defaults:
    the fingerprint of every option the planner runs with, so a saved row of other defaults (an
    older RL planner) is not read back as this cell's."""
    seeds = profile.seeds if seeds is None else seeds
    out = []
    for world in worlds:
        for end in profile.ends[world]:
            for budget in profile.budgets[world]:
                for planner in planners:
                    if planner == "brute" and budget > profile.brute_budgets.get(world, -1.0):
                        continue
                    effort: dict[str, dict[str, float]] = {"rl": {"episodes": profile.rl_episodes[world]},
                                                           "ga": {"generations": profile.ga_generations[world]},
                                                           "brute": {"time_limit": profile.brute_cap_s}}
                    options = effort.get(planner, {})
                    defaults = options_fingerprint(planner, **options)
                    for seed in range(seeds if planner in SEEDED else 1):
                        out.append({"world": world, "start": 0, "end": end, "budget": float(budget),
                                    "planner": planner, "seed": seed, "options": options, "defaults": defaults})
    return out


def cell_id(cell: dict) -> str:
    opts = "".join(f"-{k}{v:g}" if isinstance(v, float) else f"-{k}{v}" for k, v in sorted(cell["options"].items()))
    return f"{cell['world']}-{cell['start']}-{cell['end']}-B{cell['budget']:g}-{cell['planner']}{opts}-s{cell['seed']}"


@functools.cache
def paper_model(world: str) -> RewardModel:
    """The reward model of a shipped world under the ``paper`` kernel preset, loaded once per
    (worker) process: every cell of a bench runs on it."""
    from robot_ipp.reward import RewardModel
    from robot_ipp.world import load_world

    return RewardModel.for_world(load_world(world), "paper")


def run_cell(cell: dict) -> dict:
    """Run one cell (in a worker process); returns the cell with its result."""
    from robot_ipp.planners import Problem, make_options, run_planner

    problem = Problem(paper_model(cell["world"]), cell["start"], cell["end"], cell["budget"])
    res = run_planner(cell["planner"], problem, np.random.default_rng(cell["seed"]),
                      make_options(cell["planner"], **cell["options"]))
    row = {**cell, "mi": res.mi, "cost": res.cost, "wall_s": res.wall_s, "path": res.path,
           "complete": bool(res.extra.get("complete", True)), "effort": res.effort, "cpu": cpu_model(),
           "versions": versions()}
    if "curve" in res.extra:  # RL: when the answer was found (from the per-epoch learning curve)
        row["best_at"] = best_at(res.extra["curve"])
        row["torch_cpu"] = res.extra["torch_cpu"]  # the kernels torch ran (RL walks can differ across them)
        if "polish" in res.extra:  # the climb: its start(s), each one's MI before and after, and which won
            row["polish"] = {k: res.extra["polish"][k] for k in ("trials", "mi_before", "starts", "won", "start_walks")}
    return row


def best_at(curve: list[dict]) -> list[list[float]]:
    """[episodes, best MI so far] at each epoch of an RL learning curve where the best rose."""
    out: list[list[float]] = []
    for c in curve:
        if c["best_mi"] > (out[-1][1] if out else -math.inf):
            out.append([int(c["episodes"]), float(c["best_mi"])])
    return out


def read_cell(path: Path, cell: dict) -> dict | None:
    """The finished row of ``cell`` saved at ``path``, or None (missing, damaged or another cell's).
    Keys of the cell that start with '_' (file locations) are not part of its identity."""
    try:
        row = json.loads(path.read_text())
    except (OSError, ValueError):
        return None  # unreadable (e.g. the machine died mid-write): run it again
    if not isinstance(row, dict) or "mi" not in row:
        return None
    if any(row.get(k) != v for k, v in cell.items() if not k.startswith("_")):
        return None
    return row


def set_aside(path: Path) -> None:
    """Before a cell's new row is written to ``path``: a finished row already there (one of other
    options, e.g. of earlier defaults, which ``read_cell`` did not read back) moves to
    ``superseded/<name>.<its fingerprint>.json`` beside it, so no result is lost by running a
    sweep into a folder of kept runs (``superseded/`` is not read back; unreadable files are
    overwritten)."""
    try:
        old = json.loads(path.read_text())
    except (OSError, ValueError):
        return
    if isinstance(old, dict) and "mi" in old:
        dest = path.parent / "superseded" / f"{path.stem}.{old.get('defaults', 'unknown')}.json"
        dest.parent.mkdir(exist_ok=True)
        path.replace(dest)


def sweep(out_dir: Path, cells: list[dict], workers: int, backend: str = "process", ray_address: str | None = None,
          on_done: Callable[[dict, bool], None] | None = None, run: Callable[[dict], dict] = run_cell,
          ident: Callable[[dict], str] = cell_id) -> list[dict]:
    """Run the cells not already in ``out_dir/cells``; returns every row (finished before or now).

    on_done(row, computed) is called for each row as it becomes available; ``ident`` names a
    cell's file.
    """
    cdir = out_dir / "cells"
    cdir.mkdir(parents=True, exist_ok=True)
    rows, todo = [], []
    for cell in cells:
        row = read_cell(cdir / f"{ident(cell)}.json", cell)
        if row is None:
            todo.append(cell)
        else:
            rows.append(row)
            if on_done:
                on_done(row, False)
    # longest first keeps the pool busy to the end (RL and RG on area_two dominate)
    todo.sort(key=lambda c: (c["planner"] not in ("rl", "rg", "brute"), c["world"] != "area_two", -c["budget"]))
    for cell, row in run_cells(run, todo, workers, backend, ray_address):
        set_aside(cdir / f"{ident(cell)}.json")
        write_json_atomic(cdir / f"{ident(cell)}.json", row)
        rows.append(row)
        if on_done:
            on_done(row, True)
    return rows


# ------------------------------------------------------------------------------ reports


def config_key(row: dict) -> tuple:
    return (row["world"], row["start"], row["end"], row["budget"])


def summarise(rows: list[dict]) -> dict[tuple, dict[str, dict]]:
    """config -> planner -> {mean, std, n, complete, wall_s}; std: the sample standard deviation
    (n - 1 in the denominator; 0 for one run)."""
    groups: dict[tuple, dict[str, list[dict]]] = {}
    for r in rows:
        groups.setdefault(config_key(r), {}).setdefault(r["planner"], []).append(r)
    out: dict[tuple, dict[str, dict]] = {}
    for key in sorted(groups):
        out[key] = {}
        for planner, rs in groups[key].items():
            mi = np.array([r["mi"] for r in rs])
            out[key][planner] = {"mean": float(mi.mean()), "std": float(mi.std(ddof=1)) if len(rs) > 1 else 0.0, "n": len(rs),
                                 "complete": all(r["complete"] for r in rs),
                                 "wall_s": float(np.mean([r["wall_s"] for r in rs])), "values": mi.tolist()}
    return out


def loss_test(rl: list[float], other: list[float]) -> str:
    """Whether RL's shortfall is more than seed noise, in words: Welch's t-test of RL's runs
    against a seeded planner's, a one-sample t-test against a planner run once; '' when it is
    undefined (too few runs or no spread)."""
    import warnings

    from scipy import stats

    if len(rl) < 2 or (np.ptp(rl) == 0 and (len(other) < 2 or np.ptp(other) == 0)):
        return ""
    with warnings.catch_warnings():  # scipy warns when one side's runs are all equal (exact here)
        warnings.simplefilter("ignore", RuntimeWarning)
        if len(other) > 1:
            return f"Welch t-test p = {stats.ttest_ind(rl, other, equal_var=False).pvalue:.2g}"
        return f"one-sample t-test p = {stats.ttest_1samp(rl, other[0]).pvalue:.2g}"


def best_planners(cells: dict[str, dict], tol: float = 1e-9) -> set[str]:
    """The planners of one configuration's ``cells`` (planner -> at least its ``mean``) whose mean
    is the highest, ties within ``tol`` (relative) included: the table's bold, "best (or tied)"."""
    top = max(c["mean"] for c in cells.values())
    return {p for p, c in cells.items() if c["mean"] >= top - tol * abs(top)}


def best_baseline(cells: dict[str, dict]) -> str | None:
    """The planner other than RL with the highest mean in one configuration's ``cells``; None if none."""
    others = [p for p in cells if p != "rl"]
    return max(others, key=lambda p: cells[p]["mean"]) if others else None


def markdown_table(summary: dict, title: str) -> str:
    planners = [p for p in PLANNERS if any(p in cells for cells in summary.values())]
    lines = [f"### {title}", "", "| world | v_s → v_t | B [m] | " + " | ".join(planners) + " |",
             "|---|---|---:|" + "---:|" * len(planners)]
    rl_best = rl_opt = brute_done = brute_runs = 0
    losses = []
    for (world, s, t, b), cells in summary.items():
        best = best_planners(cells)
        row = []
        for p in planners:
            c = cells.get(p)
            if c is None:
                row.append("—")
                continue
            txt = f"{c['mean']:.4f}" + (f" ± {c['std']:.4f}" if c["n"] > 1 else "") + ("" if c["complete"] else " †")
            row.append(f"**{txt}**" if p in best else txt)
        lines.append(f"| {world} | {s} → {t} | {b:g} | " + " | ".join(row) + " |")
        if "rl" in cells:
            winner = best_baseline(cells)
            if "rl" in best:
                rl_best += 1
            elif winner is not None:
                w, r = cells[winner]["mean"], cells["rl"]["mean"]
                test = loss_test(cells["rl"]["values"], cells[winner]["values"])
                losses.append(f"- {world} {s} → {t}, B = {b:g} m: RL {r:.4f} vs {winner} {w:.4f} "
                              f"({100 * (r - w) / w:+.2f} %" + (f"; {test})" if test else ")"))
            if "brute" in cells and cells["brute"]["complete"]:
                brute_done += 1
                brute_runs += cells["rl"]["n"]
                opt = cells["brute"]["mean"]
                rl_opt += sum(abs(v - opt) <= 1e-9 * opt for v in cells["rl"]["values"])
    n_rl = sum("rl" in cells for cells in summary.values())
    per_planner = []
    for p in ("rl", "ga"):
        counts: dict[str, set[int]] = {}
        for (w, *_), cells in summary.items():
            if p in cells:
                counts.setdefault(w, set()).add(cells[p]["n"])
        if counts:
            per_planner.append(f"{p.upper()}: " + ", ".join(
                f"{w} {min(n)}" + (f"–{max(n)}" if max(n) > min(n) else "") for w, n in sorted(counts.items())))
    names = {"greedy": "greedy", "rg": "RG", "brute": "brute force"}
    once = [names[p] for p in planners if p in names]
    legend = ([f"Mean ± sample std over seeds ({'; '.join(per_planner)} seeds)"] if per_planner else []) + (
        [(", ".join(once[:-1]) + " and " if len(once) > 1 else "") + once[-1] + " run once"] if once else [])
    legend.append("bold: the best mean")
    if "brute" in planners:
        legend.append("† brute force stopped at its time cap (best walk so far, not the optimum)")
    lines += ["", "; ".join(legend) + "."]
    if n_rl:  # a sweep of --planners without rl has no RL count to state
        lines += ["", f"**RL is best (or tied) in {rl_best} of {n_rl} configurations.**"]
    if brute_done:
        lines.append(f"RL equals the brute-force optimum in {rl_opt} of {brute_runs} runs on the {brute_done} "
                     "configurations where brute force completed.")
    if losses:
        lines += ["", "Where RL loses (RL mean vs the best other planner; p: two-sided, over the seeds, "
                  "small when the gap is more than seed-to-seed noise):", *losses]
    return "\n".join(lines) + "\n"


EFFORT_UNIT = {"rl": "episodes + local-search trials (polish)", "ga": "distinct walks scored", "greedy": "evaluations",
               "rg": "evaluations", "brute": "complete walks"}
"""what each planner's ``effort`` counts (``PlanResult.effort``, a row's ``effort``)"""


def write_csv(path: Path, rows: list[dict]) -> None:
    cols = ["planner", "world", "start", "end", "budget", "seed", "mi", "cost", "wall_s", "complete", "effort",
            "effort_unit", "options", "defaults", "cpu", "torch_cpu", "versions", "path"]
    with replacing(path, newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for r in sorted(rows, key=lambda r: (config_key(r), PLANNERS.index(r["planner"]), r["seed"])):
            w.writerow([r["planner"], r["world"], r["start"], r["end"], r["budget"], r["seed"], f"{r['mi']:.6f}",
                        f"{r['cost']:.3f}", f"{r['wall_s']:.2f}", r["complete"], r.get("effort"),
                        EFFORT_UNIT.get(r["planner"], ""), json.dumps(r.get("options", {}), sort_keys=True),
                        r.get("defaults", ""), r.get("cpu", ""), r.get("torch_cpu", ""),
                        r.get("versions", ""), " ".join(map(str, r["path"]))])


def per_world(values: dict) -> str:
    """{'area_one': 5000, ...} as 'area_one 5000, ...' (for the table's header)."""
    return ", ".join(f"{w} {v}" for w, v in values.items())


@functools.cache
def cpu_model() -> str:
    """The processor's model name (/proc/cpuinfo on Linux), else what ``platform`` knows."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.partition(":")[2].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


@functools.cache
def versions() -> str:
    """The numerical libraries' versions a cell was planned with (torch's is pinned by the package)."""
    import scipy

    return f"Python {platform.python_version()}, numpy {np.__version__}, scipy {scipy.__version__}"


def machine() -> str:
    import os

    return f"{cpu_model()}, {os.cpu_count()} cores, Python {platform.python_version()}"


def write_reports(out_dir: Path, rows: list[dict], profile: Profile, meta: dict) -> list[Path]:
    from robot_ipp.plots import plot_bench_mi, plot_bench_runtime

    summary = summarise(rows)
    write_csv(out_dir / "runs.csv", rows)
    title = f"The paper's comparison ({profile.name} profile)"
    head = (f"Machine: {meta['machine']}; last invocation: {meta['workers']} workers ({meta['backend']}), 1 thread "
            f"each; sweep wall time {meta['wall_s'] / 60:.1f} min over {meta['invocations']} invocation(s); "
            f"RL episodes: {per_world(profile.rl_episodes)}; GA 100 x generations: {per_world(profile.ga_generations)}; "
            f"brute-force cap {profile.brute_cap_s:g} s.\n\n")
    write_text(out_dir / "table.md", head + markdown_table(summary, title))
    paths = [out_dir / "runs.csv", out_dir / "table.md",
             plot_bench_mi(summary, out_dir / "mi_vs_budget.png"), plot_bench_runtime(summary, out_dir / "runtime.png")]
    return paths


def _bench_before_the_key(out_dir: Path, old: dict, bench: str) -> str:
    """Which bench wrote a folder whose ``sweep.json`` predates its ``bench`` key: paper's had a
    profile; policy's ``summary.json`` has policies, transfer's lines; else ``bench`` (unknown)."""
    if "profile" in old:
        return "paper"
    try:
        summary = json.loads((out_dir / "summary.json").read_text())
    except (OSError, ValueError):
        return bench
    return "policy" if "policies" in summary else "transfer" if "lines" in summary else bench


@contextmanager
def sweep_clock(out_dir: Path, workers: int, backend: str, bench: str, extra: dict | None = None):
    """Yields the sweep's metadata (``sweep.json``: which ``bench`` it is, wall time and invocations
    summed over every invocation on this folder, machine, workers) and writes it back, also after
    Ctrl-C or an error. One line, before anything is written, if the folder holds another bench's
    sweep (its table and counters would be written over)."""
    meta_path = out_dir / "sweep.json"
    meta = {"bench": bench, **(extra or {}), "wall_s": 0.0, "invocations": 0}
    if meta_path.is_file():
        try:
            old = json.loads(meta_path.read_text())
            there = old.get("bench") or _bench_before_the_key(out_dir, old, bench)
        except (OSError, ValueError, AttributeError):
            old, there = {}, bench
        if there != bench:
            raise UserError(f"{out_dir} holds the results of `robot-ipp bench {there}`; give bench {bench} "
                            "its own --out folder")
        try:
            meta.update({"wall_s": float(old["wall_s"]), "invocations": int(old["invocations"])})
        except (ValueError, KeyError, TypeError):
            pass
    t0 = time.perf_counter()
    try:
        yield meta
    finally:
        meta.update({"wall_s": meta["wall_s"] + time.perf_counter() - t0, "invocations": meta["invocations"] + 1,
                     "machine": machine(), "workers": workers, "backend": backend})
        write_json_atomic(meta_path, meta)


def pick_worlds(worlds: tuple[str, ...] | None, covered: tuple[str, ...], what: str) -> tuple[str, ...]:
    """The worlds a sweep is asked for (default: all it covers); one-line UserError for another."""
    worlds = tuple(worlds or covered)
    for w in worlds:
        if w not in covered:
            raise UserError(f"{what} covers worlds {', '.join(covered)}, not '{w}'")
    return worlds


def seeds_saved(out_dir: Path) -> int:
    """1 + the highest seed among the runs saved in ``out_dir/cells`` (0 when none), read off the
    file names (``cell_id`` ends in ``-s{seed}``), so no cell is read twice."""
    seeds = [f.stem.rpartition("-s")[2] for f in (out_dir / "cells").glob("*.json")]
    return max((int(k) + 1 for k in seeds if k.isdigit()), default=0)


def read_back(out_dir: Path, cells: list[dict], ident: Callable[[dict], str] = cell_id,
              skip: AbstractSet[str] = frozenset()) -> list[dict]:
    """The finished rows saved in ``out_dir/cells`` for ``cells`` (those whose id is not in ``skip``)."""
    return [r for c in cells if ident(c) not in skip and (r := read_cell(out_dir / "cells" / f"{ident(c)}.json", c))]


def saved_rows(out_dir: Path, profile: Profile, skip: AbstractSet[str] = frozenset()) -> list[dict]:
    """Every finished run of ``profile``'s cells saved in ``out_dir/cells`` (all worlds, and as many
    seeds as any saved run has), but those whose id is in ``skip``: what the reports cover."""
    return read_back(out_dir, make_cells(profile, WORLDS, max(profile.seeds, seeds_saved(out_dir))), skip=skip)


MAX_SEEDS = 100
"""the most seeds of RL and GA a sweep may ask for (the paper's 5; 100 is 2000 cells a planner)"""


def plan_cells(profile: Profile, worlds: tuple[str, ...] = WORLDS, seeds: int | None = None,
               planners: tuple[str, ...] = PLANNERS) -> list[dict]:
    """The cells a ``bench paper`` invocation asks for; one-line UserError for an unknown world or planner."""
    pick_worlds(worlds, WORLDS, "bench paper")
    for p in planners:
        if p not in PLANNERS:
            raise UserError(f"bench paper compares planners {', '.join(PLANNERS)}, not '{p}'")
    if seeds is not None and not 1 <= seeds <= MAX_SEEDS:
        raise UserError(f"--seeds must be from 1 to {MAX_SEEDS}, got {seeds}")
    return make_cells(profile, tuple(worlds), seeds, tuple(planners))


def run_paper(out_dir: Path, profile: Profile, cells: list[dict], workers: int, backend: str = "process",
              ray_address: str | None = None, on_done=None, run=run_cell) -> tuple[list[dict], list[Path], dict]:
    """The whole command for ``cells`` (from ``plan_cells``): sweep, then reports.
    Returns (this invocation's rows, written paths, metadata)."""
    check_workers(workers)
    out_dir.mkdir(parents=True, exist_ok=True)
    with sweep_clock(out_dir, workers, backend, "paper", {"profile": asdict(profile)}) as meta:
        rows = sweep(out_dir, cells, workers, backend, ray_address, on_done, run)
    # the reports cover every finished run of the profile in the folder, also those of earlier
    # invocations with other --worlds or --seeds, so a long sweep can be run (and read) in parts
    # (every cell of this invocation is in cells/ by now, so seeds_saved covers its seeds too)
    done = rows + saved_rows(out_dir, profile, skip={cell_id(r) for r in rows})
    return rows, write_reports(out_dir, done, profile, meta), meta
