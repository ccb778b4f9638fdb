"""Is the information real? Re-estimate the GP from a recording and compare before and after.

``validate_run`` reads a recording (``robot_ipp.log.read_run``) and reports, in nats and dB:

- planned MI (the plan's f_D) vs realised MI: f_D's formula on the positions actually sampled
  (MI(y_V; y_S u y_D) under the plan's kernel), so the only difference is where the robot was;
- entropy of y_V given the pilot data only vs given pilot + collected data: the joint Gaussian
  entropy 1/2 ln|2 pi e (Sigma_VV|data + s2 I)|, both under the kernel re-fitted to pilot +
  collected data (the best estimate of the field's statistics; one field's entropy, the kernel
  being shared by the access points);
- RMSE and MAE of the posterior mean against the ground-truth field (every access point), at
  the vertices and on a dense grid of free space; "before" uses a kernel fitted to the pilot data
  alone, "after" one re-fitted (hyperparameters by maximum likelihood) to pilot + collected data;
- the same "after" figures for two comparison walks of the same budget, sampled every d metres
  at their exact positions (not driven): the shortest path v_s -> v_t, and a random feasible walk
  (valid actions only, unvisited vertices first, v_t only when nothing else fits).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from robot_ipp.errors import UserError
from robot_ipp.field import RSSField, pilot_data
from robot_ipp.gp import GPPosterior, Kernel, fit_kernel
from robot_ipp.log import RunLog
from robot_ipp.planners import Problem, check_plan
from robot_ipp.planners.walks import WalkSpace
from robot_ipp.reward import RewardModel, arc_samples, mi_direct, world_kernel
from robot_ipp.world import World


def joint_entropy(kernel: Kernel, xv: np.ndarray, x: np.ndarray) -> float:
    """Entropy [nats] of noisy readings y_V given readings at x (any values: it depends on locations only)."""
    post = GPPosterior.fit(kernel, x, np.zeros(len(x)), mean="zero")
    _, cov = post.predict(xv)
    c = cov + kernel.noise * np.eye(len(xv))
    _, logdet = np.linalg.slogdet(2 * np.pi * np.e * c)
    return 0.5 * float(logdet)


def free_grid(world: World, cell: float = 0.5, clearance: float = 0.05) -> np.ndarray:
    """Centres (N, 2) [m] of the plan's square cells that are in free space."""
    pts, _ = world.floorplan.cell_grid(cell)
    return pts[world.floorplan.clearance_at(pts) > clearance]


def _errors(post: GPPosterior, pts: np.ndarray, truth: np.ndarray) -> tuple[float | None, float | None]:
    """RMSE and MAE [dB] of the posterior mean at ``pts``; None where there are none (a floor plan
    too small for one free grid cell: JSON has no NaN)."""
    if len(pts) == 0:
        return None, None
    mu, _ = post.predict(pts, full_cov=False)
    err = mu - truth
    return float(np.sqrt(np.mean(err**2))), float(np.mean(np.abs(err)))


class _Scorer:
    """Fits and scores posteriors for one world (shared by the run and its comparisons)."""

    def __init__(self, world: World, plan_kernel: Kernel, seed: int):
        self.world = world
        self.field = RSSField(world)
        self.kernel = plan_kernel
        self.xd, self.yd = pilot_data(world, self.field)
        self.grid = free_grid(world)
        self.truth_v = self.field.value(world.vertices)
        self.truth_g = self.field.value(self.grid)
        self.seed = seed

    def fit(self, x, y) -> Kernel:
        return fit_kernel(x, y, self.kernel.name, np.random.default_rng([self.seed, 3]))

    def _fit_and_errors(self, x: np.ndarray, y: np.ndarray) -> tuple[Kernel, GPPosterior, dict]:
        """Refit the kernel to (x, y); the posterior's RMSE and MAE at the vertices and on the grid."""
        k = self.fit(x, y)
        post = GPPosterior.fit(k, x, y)
        rmse, mae = _errors(post, self.world.vertices, self.truth_v)
        g_rmse, g_mae = _errors(post, self.grid, self.truth_g)
        return k, post, {"rmse": rmse, "mae": mae, "grid_rmse": g_rmse, "grid_mae": g_mae}

    def score(self, xs: np.ndarray, ys: np.ndarray) -> tuple[dict, GPPosterior]:
        """The "after" figures for samples (xs, ys) added to the pilot data, and their posterior."""
        x = np.concatenate([self.xd, xs])
        k_after, post, err = self._fit_and_errors(x, np.concatenate([self.yd, ys]))
        return {
            "n_samples": int(len(xs)),
            "realized_mi": mi_direct(self.kernel, self.world.vertices, np.concatenate([xs, self.xd])),
            "entropy_after": joint_entropy(k_after, self.world.vertices, x),
            "entropy_before_same_kernel": joint_entropy(k_after, self.world.vertices, self.xd),
            **{f"{key}_after": v for key, v in err.items()},
            "kernel_after": k_after.to_json(),
        }, post

    def before(self) -> dict:
        k, _, err = self._fit_and_errors(self.xd, self.yd)
        return {**{f"{key}_before": v for key, v in err.items()}, "kernel_before": k.to_json()}


def world_of_run(run: RunLog) -> tuple[World, dict]:
    plan = run.attachment_json("plan.json")
    attached = run.attachment_json("world.json")
    world, _ = check_plan(plan, f"{run.path}'s attached plan.json")
    try:
        vertices = np.asarray(attached["vertices"], dtype=float)
        same = vertices.shape == world.vertices.shape and np.abs(vertices - world.vertices).max(initial=0) <= 1e-9
    except (KeyError, TypeError, ValueError):
        raise UserError(f"{run.path}: its attached world.json holds no vertex list") from None
    if not same:
        raise UserError(f"{run.path}: the world '{world.name}' found here differs from the one attached to the recording")
    return world, plan


def _number_or_none(v) -> float | None:
    """A status field as a float, or None where the recording has none (JSON has no NaN)."""
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if np.isfinite(f) else None


def validate_run(run: RunLog, png: str | Path | None = None, seed: int = 0) -> dict:
    world, plan = world_of_run(run)
    kernel = world_kernel(world, plan.get("kernel", {}).get("preset"))
    model = RewardModel(world, kernel)
    sc = _Scorer(world, kernel, seed)
    xs, ys = run.samples_xy, run.samples_rss
    if len(xs) == 0:
        raise UserError(f"{run.path} holds no WiFi samples (/wifi/rss); nothing to validate")
    report = {
        "status": run.status.get("status", "unknown"), "reason": run.status.get("reason", ""),
        "world": world.name, "start": plan["start"], "end": plan["end"], "budget": plan["budget"],
        "planner": plan.get("planner"), "distance_m": _number_or_none(run.status.get("distance_m")),
        "planned_mi": float(plan["mi"]),
    }
    before = sc.before()
    after, post = sc.score(xs, ys)
    report.update({
        "n_samples": after["n_samples"], "realized_mi": after["realized_mi"],
        "entropy_before": after["entropy_before_same_kernel"], "entropy_after": after["entropy_after"],
        **before, "rmse_after": after["rmse_after"], "mae_after": after["mae_after"],
        "grid_rmse_after": after["grid_rmse_after"], "grid_mae_after": after["grid_mae_after"],
        "kernel_after": after["kernel_after"],
    })
    rng = np.random.default_rng([seed, 4])
    comps = {}
    problem = Problem(model, plan["start"], plan["end"], float(plan["budget"]))
    walk = WalkSpace(problem).problem_walk(rng)
    for name, path in (("shortest", world.shortest_path(plan["start"], plan["end"])), ("random", walk)):
        pos = arc_samples(world.vertices[np.asarray(path)], world.sample_interval)
        c, _ = sc.score(pos, sc.field.measure(pos, rng))
        comps[name] = {"path": path, "cost": world.check_path(path), "planned_mi": model.f(path), **c}
        comps[name].pop("entropy_before_same_kernel")
    report["comparisons"] = comps
    if png is not None:
        from robot_ipp.plots import plot_validation

        report["png"] = str(plot_validation(world, post, sc.field, xs, ys, run.pose_xy, png))
    return report


def summary_lines(r: dict) -> list[str]:
    c = r["comparisons"]
    return [
        f"status {r['status']}{': ' + r['reason'] if r['reason'] else ''}; {r['n_samples']} samples over "
        + (f"{r['distance_m']:.2f} m" if r["distance_m"] is not None else "an unknown distance (no /mission/status)"),
        f"MI planned {r['planned_mi']:.4f} nats, realised {r['realized_mi']:.4f} nats "
        f"({100 * (r['realized_mi'] / r['planned_mi'] - 1):+.1f} %)" if r["planned_mi"] else
        f"MI realised {r['realized_mi']:.4f} nats",
        f"entropy of y_V: {r['entropy_before']:.2f} -> {r['entropy_after']:.2f} nats (pilot only -> pilot + samples)",
        f"RMSE at vertices: {r['rmse_before']:.2f} -> {r['rmse_after']:.2f} dB; on the free-space grid "
        + (f"{r['grid_rmse_before']:.2f} -> {r['grid_rmse_after']:.2f} dB" if r["grid_rmse_before"] is not None
           else "none (no free grid cell of 0.5 m)"),
        "same budget, other walks (MI / entropy after / RMSE after): "
        + "; ".join(f"{k} {v['realized_mi']:.3f} / {v['entropy_after']:.2f} / {v['rmse_after']:.2f} dB"
                    for k, v in c.items()),
    ]
