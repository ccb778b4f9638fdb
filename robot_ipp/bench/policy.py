"""One policy for the paper's 20 configurations: zero-shot quality and fine-tuning effort.

Per world, one conditioned Q-network (``planners.policy``) is trained on configurations drawn at
random (every v_s, every v_t, half of them tours, B uniform on a range around the paper's
budgets), so the 20 configurations of ``bench paper`` are unseen (a drawn B is never exactly
30.0). Then for each configuration:

- zero-shot: the policy's greedy walk within A' (no training), as a fraction of the RL planner's
  per-configuration result (the mean over seeds of ``bench paper``'s RL runs, read from its
  results folder);
- fine-tuning: the RL planner from the policy's network (``--init-from``), stopped as soon as its
  best walk matches that result; the episodes it took (capped at the paper's RL effort: 5000 on
  area_one, 10000 on area_two; "> cap" when it does not get there).

Outputs: ``cells/*.json`` (resumable), ``policies/*.pt``, ``table.md``, ``summary.json``,
``zero_shot.png`` and ``WORLD_policy_training.png`` (zero-shot MI on the validation set while
training).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from robot_ipp.bench import paper
from robot_ipp.bench.paper import sweep_clock
from robot_ipp.bench.runner import check_workers
from robot_ipp.errors import UserError
from robot_ipp.files import write_text
from robot_ipp.planners import options_fingerprint
from robot_ipp.world import write_json_atomic


@dataclass(frozen=True)
class PolicyProfile:
    """A policy benchmark's size, per world."""

    name: str
    worlds: tuple[str, ...]
    budget_range: dict[str, tuple[float, float]]
    """the training space's B range [m] (every v_s, every v_t, half tours)."""
    train_episodes: dict[str, int]
    """episodes of the policy's training."""
    configs: paper.Profile
    """the configurations (and the RL effort that caps fine-tuning) of this profile of bench paper."""


PROFILES = {
    "full": PolicyProfile("full", paper.WORLDS, {"area_one": (25.0, 55.0), "area_two": (90.0, 150.0)},
                          {"area_one": 20000, "area_two": 20000}, paper.PROFILES["full"]),
    "quick": PolicyProfile("quick", ("area_one",), {"area_one": (25.0, 40.0)}, {"area_one": 600}, paper.PROFILES["quick"]),
}


def make_cells(profile: PolicyProfile, worlds: tuple[str, ...], seed: int, out_dir: Path) -> tuple[list[dict], list[dict]]:
    """(policy-training cells, one per world; configuration cells, one per configuration)."""
    from robot_ipp.planners.rl import RLOptions

    trains, configs = [], []
    for w in worlds:
        lo, hi = profile.budget_range[w]
        train = {"world": w, "start": -1, "end": -1, "budget": hi, "planner": "policy-train", "seed": seed,
                 "options": {"episodes": profile.train_episodes[w], "budgets": [lo, hi]},
                 # train_policy runs learn() without plan_rl's self-imitation, Go-Explore or climb: not in its fingerprint
                 "defaults": options_fingerprint("rl", episodes=profile.train_episodes[w], imitate_every=0,
                                                 **RLOptions.V1)}
        train["_out"] = str(out_dir / "policies" / f"{policy_id(train)}.pt")
        trains.append(train)
        cap = profile.configs.rl_episodes[w]
        for end in profile.configs.ends[w]:
            for b in profile.configs.budgets[w]:
                configs.append({"world": w, "start": 0, "end": end, "budget": float(b), "planner": "policy", "seed": seed,
                                "options": {"cap": cap}, "defaults": options_fingerprint("rl", episodes=cap, **FINE_TUNE),
                                "policy": policy_id(train), "_policy": train["_out"],
                                "target": None})
    return trains, configs


def policy_id(cell: dict) -> str:
    if cell["planner"] == "policy-train":
        lo, hi = cell["options"]["budgets"]
        return f"{cell['world']}-policy-B{lo:g}-{hi:g}-ep{cell['options']['episodes']}-s{cell['seed']}"
    target = "none" if cell["target"] is None else f"{cell['target']:.4f}"
    return f"{cell['world']}-{cell['start']}-{cell['end']}-B{cell['budget']:g}-{cell['policy']}-target{target}"


FINE_TUNE = {"polish_share": 0.0}
"""fine-tuning's options beyond the RL defaults: no climb, so the episodes it took to match the
target are training episodes (a climb's trials are not; a run stopped in the climb keeps its
trained walk). The rest are today's defaults (three basins imitated, returns to the runner-ups on
long walks), as the reference is today's RL. The README's tables of both worlds are of this
planner (its table labelled as the earlier measurement, of the paper's loop)."""


def run_policy_cell(cell: dict) -> dict:
    """Train a policy, or evaluate one on a configuration (zero-shot, then fine-tune to the target)."""
    from robot_ipp.planners import Problem, make_options, run_planner

    model = paper.paper_model(cell["world"])
    if cell["planner"] == "policy-train":
        from robot_ipp.planners.policy import ConfigSpace, train_policy
        from robot_ipp.planners.rl import RLOptions

        lo, hi = cell["options"]["budgets"]
        trained = train_policy(model, ConfigSpace(lo, hi), RLOptions(episodes=cell["options"]["episodes"]),
                               np.random.default_rng(cell["seed"]), cell["_out"])
        return {**cell, "mi": trained.evals[-1]["mean_mi"], "wall_s": trained.wall_s, "evals": trained.evals,
                "complete": True}
    problem = Problem(model, cell["start"], cell["end"], cell["budget"])
    zs = run_planner("policy", problem, np.random.default_rng(cell["seed"]), make_options("policy", init_from=cell["_policy"]))
    row = {**cell, "zero_shot_mi": zs.mi, "zero_shot_path": zs.path, "zero_shot_s": zs.wall_s}
    target = cell["target"]
    if target is None or zs.mi >= target - 1e-9:
        return {**row, "mi": zs.mi, "path": zs.path, "episodes": 0, "matched": target is not None, "wall_s": zs.wall_s,
                "complete": True}
    hit = {}

    def progress(done: int, total: int, stats: dict) -> None:
        if stats["best_mi"] >= target - 1e-9 and "at" not in hit:
            hit["at"] = done

    t0 = time.perf_counter()
    res = run_planner("rl", problem, np.random.default_rng(cell["seed"]),
                      make_options("rl", episodes=cell["options"]["cap"], init_from=cell["_policy"], **FINE_TUNE,
                                   stop=lambda: "at" in hit), progress)
    return {**row, "mi": res.mi, "path": res.path, "episodes": hit.get("at"), "matched": "at" in hit,
            "wall_s": time.perf_counter() - t0, "complete": True}


def rl_reference(ref_dir: Path | None, profile: PolicyProfile) -> dict[tuple, float]:
    """(world, start, end, budget) -> mean MI of the RL runs of ``bench paper`` in ``ref_dir``."""
    if ref_dir is None:
        return {}
    if not (ref_dir / "cells").is_dir():
        raise UserError(f"--reference {ref_dir} holds no bench paper results (no cells/ folder); run "
                        f"`robot-ipp bench paper --out {ref_dir}` first, or leave --reference out")
    cells = paper.make_cells(profile.configs, paper.WORLDS, planners=("rl",))
    rows = paper.read_back(ref_dir, cells)
    if not rows:  # e.g. every saved RL run is of earlier RL defaults: not silently zero-shot only
        raise UserError(f"--reference {ref_dir} holds no RL run of these configurations with the current RL options; "
                        f"run `robot-ipp bench paper --out {ref_dir} --planners rl` first, or leave --reference out")
    return {k: v["rl"]["mean"] for k, v in paper.summarise(rows).items()}


def markdown(rows: list[dict], trains: list[dict], profile: PolicyProfile, meta: dict) -> str:
    out = [f"### One policy for the paper's configurations ({profile.name} profile)", "",
           f"Machine: {meta['machine']}; wall time {meta['wall_s'] / 60:.1f} min over {meta['invocations']} invocation(s).",
           ""]
    for t in trains:
        lo, hi = t["options"]["budgets"]
        out.append(f"- {t['world']}: one conditioned network trained for {t['options']['episodes']} episodes on "
                   f"<any v_s, any v_t (half tours), B ~ U[{lo:g}, {hi:g}] m> in {t['wall_s'] / 60:.1f} min; "
                   f"zero-shot mean MI on its 20 validation configurations {t['evals'][0]['mean_mi']:.3f} (untrained) -> "
                   f"{t['evals'][-1]['mean_mi']:.3f}.")
    out += ["", "| world | v_s → v_t | B [m] | RL (per configuration) | zero-shot | zero-shot / RL | "
            "fine-tuning episodes to match RL |", "|---|---|---:|---:|---:|---:|---:|"]
    fracs = []
    for r in sorted(rows, key=paper.config_key):
        ref = r["target"]
        frac = r["zero_shot_mi"] / ref if ref else None
        if frac is not None:
            fracs.append(frac)
        tuned = "—" if ref is None else (str(r["episodes"]) if r["matched"] else f"> {r['options']['cap']} "
                                         f"(best {r['mi']:.4f})")
        out.append(f"| {r['world']} | {r['start']} → {r['end']} | {r['budget']:g} | "
                   f"{'—' if ref is None else f'{ref:.4f}'} | {r['zero_shot_mi']:.4f} | "
                   f"{'—' if frac is None else f'{100 * frac:.1f} %'} | {tuned} |")
    if fracs:
        matched = [r for r in rows if r["target"] is not None]
        n_m = sum(r["matched"] for r in matched)
        eps = [r["episodes"] for r in matched if r["matched"]]
        out += ["", f"**Zero-shot: {100 * np.mean(fracs):.1f} % of the per-configuration RL result on average "
                f"(min {100 * min(fracs):.1f} %, max {100 * max(fracs):.1f} %) over {len(fracs)} configurations; "
                f"fine-tuning matched RL in {n_m} of {len(matched)}"
                + (f", median {int(np.median(eps))} episodes" if eps else "") + ".**"]
    return "\n".join(out) + "\n"


def check_worlds(profile: PolicyProfile, worlds: tuple[str, ...] | None) -> tuple[str, ...]:
    return paper.pick_worlds(worlds, profile.worlds, f"the {profile.name} policy profile")


def run_policy_bench(out_dir: Path, profile: PolicyProfile, worlds: tuple[str, ...] | None = None, seed: int = 0,
                     ref: dict[tuple, float] | None = None, workers: int = 1, backend: str = "process",
                     ray_address: str | None = None, on_done=None) -> tuple[list[dict], list[Path], dict]:
    """Train the policies, then zero-shot + fine-tune on each configuration; ``ref`` is the RL
    reference per configuration (``rl_reference``; none: zero-shot only). Then the reports."""
    from robot_ipp.plots import plot_policy_evals, plot_zero_shot

    worlds = check_worlds(profile, worlds)
    check_workers(workers)
    ref = ref or {}
    out_dir.mkdir(parents=True, exist_ok=True)
    all_trains, all_configs = make_cells(profile, profile.worlds, seed, out_dir)
    for c in all_configs:
        c["target"] = ref.get(paper.config_key(c))
    trains = [c for c in all_trains if c["world"] in worlds]
    configs = [c for c in all_configs if c["world"] in worlds]
    with sweep_clock(out_dir, workers, backend, "policy") as meta:
        for t in trains:  # a policy whose file went missing is trained again (its cells need it)
            if not Path(t["_out"]).is_file():
                (out_dir / "cells" / f"{policy_id(t)}.json").unlink(missing_ok=True)
        done_trains = paper.sweep(out_dir, trains, workers, backend, ray_address, on_done, run_policy_cell, policy_id)
        rows = paper.sweep(out_dir, configs, workers, backend, ray_address, on_done, run_policy_cell, policy_id)
    # the reports cover the whole folder: finished runs of other worlds (earlier --worlds) too
    done_trains += paper.read_back(out_dir, [c for c in all_trains if c["world"] not in worlds], policy_id)
    rows += paper.read_back(out_dir, [c for c in all_configs if c["world"] not in worlds], policy_id)
    write_text(out_dir / "table.md", markdown(rows, done_trains, profile, meta))
    write_json_atomic(out_dir / "summary.json", {"profile": asdict(profile), "policies": done_trains, "configs": rows})
    paths = [out_dir / "table.md", out_dir / "summary.json", plot_zero_shot(rows, out_dir / "zero_shot.png")]
    paths += [plot_policy_evals(t["evals"], out_dir / f"{t['world']}_policy_training.png") for t in done_trains]
    return done_trains + rows, paths, meta
