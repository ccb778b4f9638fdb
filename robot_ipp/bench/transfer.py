"""Transfer learning (Section V.D, Figs. 10-12): random initialisation vs fine-tuning a base network.

For each world a base Q-network is trained on one configuration, then every target configuration
is learnt twice with the same seed and episodes: from a random network, and from the base's
(``--init-from``: its learned parameters; the run starts from the base network's own walk, and
explores from epsilon 0.3 instead of 0.9). The experiments are the paper's:

- budgets: base <0, 0, 50> on area_one -> B = 30, 35, 40, 45 (tours); area_two <0, 0, 140> -> 100-130;
- terminals: base <0, 26, 50> (area_one), <0, 60, 140> (area_two) -> three other v_t;
- starts: the same bases -> three other v_s.

The paper does not list its other vertices; here they are the feasible vertices nearest to the
10th, 50th and 90th percentile of shortest-path distance from the base's vertex (near, middle,
far), so "distance from the base" is what varies, as in the paper's discussion.

Outputs: ``cells/*.json`` (one per run, resumable like ``bench paper``), ``curves.csv`` (every
epoch of every run), ``table.md`` (final best MI and episodes to 95 % for each pair, a verdict
per target), and one PNG per world and experiment, like Figs. 10-12.
"""

from __future__ import annotations

import csv
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from robot_ipp.bench.paper import paper_model, pick_worlds, read_back, sweep, sweep_clock
from robot_ipp.bench.runner import check_workers
from robot_ipp.files import replacing, write_text
from robot_ipp.planners import options_fingerprint
from robot_ipp.world import write_json_atomic

EXPERIMENTS = ("budget", "terminal", "start")
WORLDS = ("area_one", "area_two")
THRESHOLD = 0.95


@dataclass(frozen=True)
class TransferProfile:
    """A transfer sweep's size, per world."""

    name: str
    worlds: tuple[str, ...]
    tour_base: dict[str, tuple[int, int, float]]
    """<v_s, v_t = v_s, B> of the base whose network the budget targets start from."""
    path_base: dict[str, tuple[int, int, float]]
    """<v_s, v_t, B> of the base for the other terminals and starts."""
    budgets: dict[str, tuple[float, ...]]
    """the budget targets [m] (tours)."""
    others: int
    """other terminals and starts per experiment (near, middle, far)."""
    base_episodes: dict[str, int]
    episodes: dict[str, int]
    """episodes of each target run (random and fine-tuned alike)."""


PROFILES = {
    "full": TransferProfile("full", WORLDS, {"area_one": (0, 0, 50.0), "area_two": (0, 0, 140.0)},
                            {"area_one": (0, 26, 50.0), "area_two": (0, 60, 140.0)},
                            {"area_one": (30.0, 35.0, 40.0, 45.0), "area_two": (100.0, 110.0, 120.0, 130.0)}, 3,
                            {"area_one": 5000, "area_two": 10000}, {"area_one": 3000, "area_two": 2000}),
    "quick": TransferProfile("quick", ("area_one",), {"area_one": (0, 0, 30.0)}, {"area_one": (0, 26, 30.0)},
                             {"area_one": (32.0,)}, 1, {"area_one": 600}, {"area_one": 200}),
}


def spread_vertices(world, anchor: int, exclude: set[int], k: int, feasible) -> list[int]:
    """k vertices at the 10th/50th/90th-style percentiles of shortest distance from ``anchor``
    (near to far), among those not excluded that satisfy ``feasible(v)``."""
    cand = sorted((float(world.shortest[anchor, v]), v) for v in range(world.n_vertices) if v not in exclude and feasible(v))
    if not cand:
        return []
    qs = [0.5] if k == 1 else list(np.linspace(0.1, 0.9, k))
    out: list[int] = []
    for q in qs:
        target = np.quantile([d for d, _ in cand], q)
        for _, v in sorted(cand, key=lambda dv: (abs(dv[0] - target), dv[1])):
            if v not in out:
                out.append(v)
                break
    return out


def search_options() -> dict:
    """The RL search options the experiment runs with: v1's (``RLOptions.V1``: one best walk imitated,
    no Go-Explore, no climb). The figures compare learning curves, which a climb within the effort
    would end at 60 % of the episodes; they were measured with these (README)."""
    from robot_ipp.planners.rl import RLOptions

    return dict(RLOptions.V1)


def _base_cell(world: str, cfg: tuple[int, int, float], kind: str, episodes: int, seed: int, out_dir: Path) -> dict:
    s, t, b = cfg
    cell = {"world": world, "start": s, "end": t, "budget": b, "planner": "rl", "seed": seed,
            "options": {"episodes": episodes}, "defaults": options_fingerprint("rl", episodes=episodes, **search_options()),
            "role": f"base-{kind}"}
    cell["_checkpoint"] = str(out_dir / "bases" / f"{transfer_id(cell)}.pt")
    return cell


def _target_pair(base: dict, experiment: str, s: int, t: int, b: float, episodes: int) -> list[dict]:
    """The random-initialised and the fine-tuned run of one target (same seed and episodes)."""
    out = []
    for init in ("random", "fine-tune"):
        cell = {"world": base["world"], "start": s, "end": t, "budget": b, "planner": "rl", "seed": base["seed"],
                "options": {"episodes": episodes}, "defaults": options_fingerprint("rl", episodes=episodes, **search_options()),
                "role": experiment, "init": init,
                "base": transfer_id(base) if init == "fine-tune" else None}
        if init == "fine-tune":
            cell["_init_from"] = base["_checkpoint"]
        out.append(cell)
    return out


def make_cells(profile: TransferProfile, worlds: tuple[str, ...], seed: int, out_dir: Path) -> tuple[list[dict], list[dict]]:
    """(base cells, target cells). A target cell names its base by ``base`` (the base's cell id)."""
    from robot_ipp.world import load_world

    bases, targets = [], []
    for w in worlds:
        world = load_world(w)
        sp = world.shortest
        ep, bep = profile.episodes[w], profile.base_episodes[w]
        tb = _base_cell(w, profile.tour_base[w], "tour", bep, seed, out_dir)
        pb = _base_cell(w, profile.path_base[w], "path", bep, seed, out_dir)
        bases += [tb, pb]
        for b in profile.budgets[w]:
            targets += _target_pair(tb, "budget", tb["start"], tb["end"], b, ep)
        s0, t0, b0 = pb["start"], pb["end"], pb["budget"]
        ends = spread_vertices(world, t0, {s0, t0}, profile.others, lambda v, s0=s0, b0=b0, sp=sp: sp[s0, v] <= b0)
        starts = spread_vertices(world, s0, {s0, t0}, profile.others, lambda v, t0=t0, b0=b0, sp=sp: sp[v, t0] <= b0)
        for t in ends:
            targets += _target_pair(pb, "terminal", s0, t, b0, ep)
        for s in starts:
            targets += _target_pair(pb, "start", s, t0, b0, ep)
    return bases, targets


def transfer_id(cell: dict) -> str:
    init = cell.get("init") or "base"
    return (f"{cell['world']}-{cell['role']}-{cell['start']}-{cell['end']}-B{cell['budget']:g}-{init}"
            f"-ep{cell['options']['episodes']}-s{cell['seed']}")


def run_transfer_cell(cell: dict) -> dict:
    """One base or target run (in a worker process): the cell with its result and learning curve."""
    from robot_ipp.planners import Problem, make_options, run_planner

    problem = Problem(paper_model(cell["world"]), cell["start"], cell["end"], cell["budget"])
    extra = {"checkpoint": cell["_checkpoint"]} if "_checkpoint" in cell else {}
    if cell.get("_init_from"):
        extra["init_from"] = cell["_init_from"]
    res = run_planner("rl", problem, np.random.default_rng(cell["seed"]),
                      make_options("rl", **cell["options"], **search_options(), **extra))
    return {**cell, "mi": res.mi, "cost": res.cost, "wall_s": res.wall_s, "path": res.path, "complete": True,
            "effort": res.episodes, "curve": res.extra["curve"]}


# ------------------------------------------------------------------------------ reports


def episodes_to(curve: list[dict], target: float, key: str) -> int | None:
    """Episodes until ``key`` of an epoch first reaches ``target`` (None: never)."""
    for row in curve:
        if row[key] >= target - 1e-12:
            return int(row["episodes"])
    return None


def pair_summary(rows: list[dict]) -> list[dict]:
    """One line per target: both runs' final best MI and episodes to 95 % of the better one."""
    runs: dict[tuple, dict[str, dict]] = {}
    for r in rows:
        if r.get("init"):
            runs.setdefault((r["world"], r["role"], r["start"], r["end"], r["budget"]), {})[r["init"]] = r
    out = []
    for key in sorted(runs, key=lambda k: (k[0], EXPERIMENTS.index(k[1]), k[2], k[3], k[4])):
        pair = runs[key]
        if set(pair) != {"random", "fine-tune"}:
            continue
        best = max(p["mi"] for p in pair.values())
        line = {"world": key[0], "experiment": key[1], "start": key[2], "end": key[3], "budget": key[4], "best": best}
        for init, p in pair.items():
            line[init] = {"mi": p["mi"], "reward95": episodes_to(p["curve"], THRESHOLD * best, "avg_reward"),
                          "best99": episodes_to(p["curve"], 0.99 * best, "best_mi"),
                          "first_reward": p["curve"][0]["avg_reward"] if p["curve"] else None}
        out.append(line)
    return out


def _fmt(n: int | None, total: int) -> str:
    return f"> {total}" if n is None else str(n)


def verdict(line: dict) -> str:
    f, r = line["fine-tune"], line["random"]
    inf = float("inf")
    fr, rr = f["reward95"] or inf, r["reward95"] or inf
    if fr < rr:
        return "helps"
    if fr > rr:
        return "hurts"
    return "no difference"


def markdown(lines: list[dict], profile: TransferProfile, meta: dict) -> str:
    out = [f"### Transfer learning ({profile.name} profile)", "",
           f"Machine: {meta['machine']}; wall time {meta['wall_s'] / 60:.1f} min over {meta['invocations']} "
           f"invocation(s); base runs {profile.base_episodes} episodes, target runs {profile.episodes} episodes each "
           "(random and fine-tuned alike, same seed).", "",
           "| world | experiment | v_s → v_t | B [m] | best MI random | best MI fine-tuned | episodes to 95 % (reward) "
           "random / fine-tuned | episodes to 99 % (best) random / fine-tuned | first-epoch reward random / fine-tuned "
           "| transfer |", "|---|---|---|---:|---:|---:|---:|---:|---:|---|"]
    for ln in lines:
        total = profile.episodes[ln["world"]]
        r, f = ln["random"], ln["fine-tune"]
        out.append(f"| {ln['world']} | {ln['experiment']} | {ln['start']} → {ln['end']} | {ln['budget']:g} | "
                   f"{r['mi']:.4f} | {f['mi']:.4f} | {_fmt(r['reward95'], total)} / {_fmt(f['reward95'], total)} | "
                   f"{_fmt(r['best99'], total)} / {_fmt(f['best99'], total)} | {r['first_reward']:.2f} / "
                   f"{f['first_reward']:.2f} | {verdict(ln)} |")
    counts = {v: sum(verdict(ln) == v for ln in lines) for v in ("helps", "hurts", "no difference")}
    out += ["", "Episodes to 95 % (reward): the first epoch whose average episode reward (the paper's y axis) "
            "reaches 95 % of the better of the two final best MIs; 99 % (best): the same for the best MI so far. "
            "Transfer helps when the fine-tuned run gets to 95 % in fewer episodes.", "",
            f"**Transfer helps in {counts['helps']} of {len(lines)} targets, hurts in {counts['hurts']}, "
            f"makes no difference in {counts['no difference']}.**"]
    return "\n".join(out) + "\n"


def write_curves(path: Path, rows: list[dict]) -> None:
    cols = ["world", "experiment", "start", "end", "budget", "init", "epoch", "episodes", "avg_reward", "valid_frac",
            "best_mi", "epsilon"]
    with replacing(path, newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for r in sorted(rows, key=lambda r: (r["world"], r["role"], r["start"], r["end"], r["budget"], r.get("init") or "")):
            for c in r["curve"]:
                w.writerow([r["world"], r["role"], r["start"], r["end"], r["budget"], r.get("init") or "base",
                            c["epoch"], c["episodes"], f"{c['avg_reward']:.6f}", f"{c['valid_frac']:.4f}",
                            f"{c['best_mi']:.6f}", f"{c['epsilon']:.4f}"])


def write_reports(out_dir: Path, rows: list[dict], profile: TransferProfile, meta: dict) -> list[Path]:
    from robot_ipp.plots import plot_transfer

    lines = pair_summary(rows)
    write_curves(out_dir / "curves.csv", rows)
    write_text(out_dir / "table.md", markdown(lines, profile, meta))
    write_json_atomic(out_dir / "summary.json", {"lines": lines, "profile": asdict(profile)})
    paths = [out_dir / "curves.csv", out_dir / "table.md", out_dir / "summary.json"]
    for w in sorted({r["world"] for r in rows}):
        for exp in EXPERIMENTS:
            pairs = [r for r in rows if r["world"] == w and r["role"] == exp]
            if pairs:
                paths.append(plot_transfer(pairs, f"{w}: {exp}", out_dir / f"{w}_{exp}.png"))
    return paths


def check_worlds(profile: TransferProfile, worlds: tuple[str, ...] | None) -> tuple[str, ...]:
    """The worlds asked for (default: the profile's); one-line UserError for one the profile lacks."""
    return pick_worlds(worlds, profile.worlds, f"the {profile.name} transfer profile")


def run_transfer(out_dir: Path, profile: TransferProfile, worlds: tuple[str, ...] | None = None, seed: int = 0,
                 workers: int = 1, backend: str = "process", ray_address: str | None = None,
                 on_done=None) -> tuple[list[dict], list[Path], dict]:
    """Bases first (in parallel), then every target pair (in parallel); then the reports."""
    worlds = check_worlds(profile, worlds)
    check_workers(workers)
    out_dir.mkdir(parents=True, exist_ok=True)
    bases, targets = make_cells(profile, worlds, seed, out_dir)
    with sweep_clock(out_dir, workers, backend, "transfer") as meta:
        # a base whose checkpoint went missing is trained again (its targets need the file)
        for b in bases:
            if not Path(b["_checkpoint"]).is_file():
                (out_dir / "cells" / f"{transfer_id(b)}.json").unlink(missing_ok=True)
        rows = sweep(out_dir, bases, workers, backend, ray_address, on_done, run_transfer_cell, transfer_id)
        rows += sweep(out_dir, targets, workers, backend, ray_address, on_done, run_transfer_cell, transfer_id)
    return rows, write_reports(out_dir, rows + finished_elsewhere(out_dir, profile, worlds, seed), profile, meta), meta


def finished_elsewhere(out_dir: Path, profile: TransferProfile, worlds: tuple[str, ...], seed: int) -> list[dict]:
    """Finished runs in ``out_dir`` of the profile's other worlds (earlier invocations with other
    --worlds): the reports cover the whole folder, so a long sweep can be run in parts."""
    others = tuple(w for w in profile.worlds if w not in worlds)
    if not others:
        return []
    bases, targets = make_cells(profile, others, seed, out_dir)
    return read_back(out_dir, bases + targets, transfer_id)
