"""Pictures: top-down map renders. The only matplotlib importer (Agg backend, files only)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from robot_ipp.errors import UserError  # noqa: E402
from robot_ipp.files import replacing  # noqa: E402
from robot_ipp.floorplan import HEAVY, LIGHT  # noqa: E402
from robot_ipp.world import World, check_not_world_file  # noqa: E402


def map_grid(world: World, n_points: int = 20000) -> tuple[np.ndarray, tuple[int, int], tuple[float, float, float, float]]:
    """A regular grid over the floor plan: points (N, 2) [m], (rows, cols), extent."""
    xmin, xmax, ymin, ymax = world.floorplan.extent
    step = np.sqrt((xmax - xmin) * (ymax - ymin) / n_points)
    xs = np.arange(xmin + step / 2, xmax, step)
    ys = np.arange(ymin + step / 2, ymax, step)
    gx, gy = np.meshgrid(xs, ys)
    return np.stack([gx.ravel(), gy.ravel()], axis=1), gx.shape, (xmin, xmax, ymin, ymax)


def _walls_rgba(world: World) -> np.ndarray:
    lab = world.floorplan.labels
    rgba = np.zeros(lab.shape + (4,))
    rgba[lab == LIGHT] = (0.45, 0.45, 0.45, 1.0)
    rgba[lab == HEAVY] = (0.05, 0.05, 0.05, 1.0)
    return rgba


def render_map(
    world: World,
    out: str | Path,
    layer: np.ndarray | None = None,
    layer_label: str = "",
    title: str = "",
    path: list[int] | None = None,
    points: np.ndarray | None = None,
    cmap: str = "viridis",
    ids: bool = True,
    trajectory: np.ndarray | None = None,
) -> Path:
    """Draw walls, graph (with ids), access points, pilot locations, and optionally a colour layer.

    layer: values on ``map_grid(world)`` (flattened), drawn over free space only.
    path: a walk to draw on top; points: (N, 2) extra points (e.g. samples) to mark.
    """
    out = Path(out)
    plan = world.floorplan
    xmin, xmax, ymin, ymax = plan.extent
    width = 11.0
    height = max(4.0, width * (ymax - ymin) / (xmax - xmin) * 0.9 + 1.0)
    fig, ax = plt.subplots(figsize=(width, height), dpi=110)
    if layer is not None:
        _, shape, ext = map_grid(world)
        # walls are drawn over the layer at the floor plan's own resolution
        im = ax.imshow(np.asarray(layer).reshape(shape), origin="lower", extent=ext, cmap=cmap, interpolation="bilinear")
        fig.colorbar(im, ax=ax, shrink=0.8, label=layer_label)
    ax.imshow(_walls_rgba(world), extent=plan.extent, interpolation="nearest")
    v = world.vertices
    for a, b in world.edges:
        ax.plot(v[[a, b], 0], v[[a, b], 1], color="white", lw=2.2, zorder=2)
        ax.plot(v[[a, b], 0], v[[a, b], 1], color="tab:green", lw=1.0, zorder=3)
    ax.scatter(v[:, 0], v[:, 1], s=36, facecolor="white", edgecolor="tab:green", zorder=4, label="way-points")
    if ids:
        fs = 6 if world.n_vertices > 40 else 7
        for i, (x, y) in enumerate(v):
            ax.annotate(str(i), (x, y), xytext=(3, 3), textcoords="offset points", fontsize=fs, zorder=5)
    if len(world.pilot):
        ax.scatter(world.pilot[:, 0], world.pilot[:, 1], marker="x", s=28, color="tab:orange", zorder=5, label="pilot")
    ax.scatter(world.access_points[:, 0], world.access_points[:, 1], marker="^", s=70, color="tab:red",
               edgecolor="black", zorder=6, label="access points")
    if path is not None and len(path) > 1:
        p = v[np.asarray(path)]
        ax.plot(p[:, 0], p[:, 1], color="tab:red", lw=2.5, alpha=0.8, zorder=6, label="path")
    if trajectory is not None and len(trajectory):
        ax.plot(trajectory[:, 0], trajectory[:, 1], color="tab:blue", lw=1.2, zorder=7, label="driven")
    if points is not None and len(points):
        ax.scatter(points[:, 0], points[:, 1], s=10, color="black", zorder=8, label="samples")
    ax.set_xlim(xmin, xmax)
    ax.set_ylim(ymin, ymax)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title or world.name)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    fig.legend(*ax.get_legend_handles_labels(), loc="lower center", ncol=5, fontsize=8, frameon=False)
    return _save(fig, out)



def plot_curves(runs: list[tuple[str, list[dict]]], out: str | Path) -> Path:
    """Learning curves: average episode reward and best MI so far per epoch, one line per run."""
    out = Path(out)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4.5), dpi=110)
    for label, rows in runs:
        ep = [r["epoch"] for r in rows]
        ax1.plot(ep, [r["avg_reward"] for r in rows], label=label)
        ax2.plot(ep, [r["best_mi"] for r in rows], label=label)
    ax1.set_xlabel("epoch (50 episodes)")
    ax1.set_ylabel("average episode reward f_D([v_s]) + sum r [nats]")
    ax2.set_xlabel("epoch (50 episodes)")
    ax2.set_ylabel("best MI so far [nats]")
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    return _save(fig, out)


def plot_policy_evals(evals: list[dict], out: str | Path) -> Path:
    """A policy's learning curve: zero-shot mean MI on its validation configurations vs episodes."""
    fig, ax = plt.subplots(figsize=(6.5, 4), dpi=110)
    ax.plot([e["episodes"] for e in evals], [e["mean_mi"] for e in evals], marker="o", ms=3)
    ax.set_xlabel("training episodes (configurations drawn at random)")
    ax.set_ylabel("zero-shot mean MI, validation set [nats]")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return _save(fig, Path(out))


def plot_transfer(rows: list[dict], title: str, out: str | Path) -> Path:
    """Figs. 10-12: one panel per target configuration, average episode reward per epoch of the
    random-initialised and the fine-tuned run (best MI so far dotted)."""
    targets = sorted({(r["start"], r["end"], r["budget"]) for r in rows})
    fig, axes = plt.subplots(1, len(targets), figsize=(4.2 * len(targets), 3.8), dpi=110, squeeze=False)
    for ax, (s, t, b) in zip(axes[0], targets):
        for r in rows:
            if (r["start"], r["end"], r["budget"]) != (s, t, b):
                continue
            colour = "tab:orange" if r.get("init") == "fine-tune" else "tab:blue"
            ep = [c["episodes"] for c in r["curve"]]
            ax.plot(ep, [c["avg_reward"] for c in r["curve"]], color=colour, label=r.get("init"), marker=".", ms=3)
            ax.plot(ep, [c["best_mi"] for c in r["curve"]], color=colour, ls=":", lw=1)
        ax.set_title(f"<{s}, {t}, {b:g} m>", fontsize=9)
        ax.set_xlabel("episodes")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("average reward per epoch [nats] (dotted: best MI)")
    axes[0][0].legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    return _save(fig, Path(out))


def plot_zero_shot(rows: list[dict], out: str | Path) -> Path:
    """Zero-shot MI of one policy per world vs the per-configuration RL result, per configuration."""
    worlds = sorted({r["world"] for r in rows})
    fig, axes = plt.subplots(1, max(len(worlds), 1), figsize=(6.5 * max(len(worlds), 1), 4), dpi=110, squeeze=False)
    for ax, w in zip(axes[0], worlds):
        rs = sorted((r for r in rows if r["world"] == w), key=lambda r: (r["end"] != r["start"], r["budget"]))
        x = np.arange(len(rs))
        labels = [f"{'tour' if r['end'] == r['start'] else 'to ' + str(r['end'])}\n{r['budget']:g} m" for r in rs]
        ax.bar(x - 0.2, [r["zero_shot_mi"] for r in rs], 0.4, label="zero-shot (one policy)")
        ax.bar(x + 0.2, [r["target"] if r["target"] is not None else np.nan for r in rs], 0.4,
               label="RL trained per configuration")
        ax.set_xticks(x, labels, fontsize=7)
        ax.set_ylabel("MI [nats]")
        ax.set_title(w)
        ax.grid(alpha=0.3, axis="y")
        ax.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, Path(out))


def plot_policy_climb(curves: dict[str, dict[str, tuple[list[int], list[float]]]], out: str | Path) -> Path:
    """Per world, per configuration: MI as a share of the per-configuration RL result [%] against
    the climbing trials after the zero-shot walk (``curves[world][label] = (trials, percents)``)."""
    worlds = sorted(curves)
    fig, axes = plt.subplots(1, max(len(worlds), 1), figsize=(6.5 * max(len(worlds), 1), 4), dpi=110, squeeze=False)
    for ax, w in zip(axes[0], worlds):
        for label, (x, y) in curves[w].items():
            ax.plot(x, y, marker="o", ms=3, lw=1.2, ls="-" if label.startswith("tour") else "--", label=label)
        ax.axhline(100.0, color="k", lw=0.8)
        ax.set_xlabel("climbing trials after the zero-shot walk")
        ax.set_ylabel("MI / per-configuration RL [%] (mean over seeds)")
        ax.set_title(w)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    return _save(fig, Path(out))


def plot_validation(world: World, post, field, xs: np.ndarray, ys: np.ndarray, traj: np.ndarray,
                    out: str | Path) -> Path:
    """Four panels: ground truth (strongest AP), samples on the trajectory, posterior mean, std."""
    out = Path(out)
    pts, shape, ext = map_grid(world, 12000)
    free = world.floorplan.clearance_at(pts) > 0
    truth = field.value(pts).max(axis=1)
    mu, var = post.predict(pts, full_cov=False)
    best = mu.max(axis=1)
    std = np.sqrt(var)
    lo, hi = np.percentile(truth[free], [2, 98])
    xmin, xmax, ymin, ymax = world.floorplan.extent
    aspect = (ymax - ymin) / (xmax - xmin)
    fig, axes = plt.subplots(2, 2, figsize=(13, 13 * aspect + 1.5), dpi=100)
    panels = [("ground truth: strongest AP [dBm]", truth, "viridis", (lo, hi)),
              ("samples on the driven trajectory [dBm]", None, "viridis", (lo, hi)),
              ("posterior mean, pilot + samples [dBm]", best, "viridis", (lo, hi)),
              ("posterior std [dB]", std, "magma", (None, None))]
    for ax, (title, layer, cmap, (vmin, vmax)) in zip(axes.ravel(), panels):
        if layer is not None:
            img = np.where(free, layer, np.nan).reshape(shape)
            im = ax.imshow(img, origin="lower", extent=ext, cmap=cmap, vmin=vmin, vmax=vmax, interpolation="nearest")
            fig.colorbar(im, ax=ax, shrink=0.75)
        ax.imshow(_walls_rgba(world), extent=world.floorplan.extent, interpolation="nearest")
        if layer is None:
            if len(traj):
                ax.plot(traj[:, 0], traj[:, 1], color="tab:red", lw=1.2, label="trajectory")
            sc = ax.scatter(xs[:, 0], xs[:, 1], c=ys.max(axis=1), cmap=cmap, vmin=vmin, vmax=vmax, s=18,
                            edgecolor="black", linewidth=0.3, zorder=5, label="samples")
            fig.colorbar(sc, ax=ax, shrink=0.75)
            ax.scatter(world.pilot[:, 0], world.pilot[:, 1], marker="x", color="tab:orange", s=25, label="pilot")
            ax.legend(fontsize=7, loc="upper right")
        ax.scatter(world.access_points[:, 0], world.access_points[:, 1], marker="^", s=40, color="tab:red",
                   edgecolor="black", zorder=6)
        ax.set_xlim(xmin, xmax)
        ax.set_ylim(ymin, ymax)
        ax.set_aspect("equal")
        ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return _save(fig, out)


_PLANNER_STYLE = {"rl": ("tab:red", "o"), "ga": ("tab:blue", "s"), "greedy": ("tab:green", "^"),
                  "rg": ("tab:purple", "D"), "brute": ("black", "x")}


def plot_bench_mi(summary: dict, out: str | Path) -> Path:
    """Best path MI vs budget per planner (mean, std bars): one panel per world and tour/non-tour
    (the paper's Figs. 8-9). summary: (world, v_s, v_t, B) -> planner -> {mean, std, complete}."""
    out = Path(out)
    panels = sorted({(w, s, t) for (w, s, t, _) in summary})
    by_world = sorted({p[0] for p in panels})
    column = {w: [p for p in panels if p[0] == w] for w in by_world}  # a world's configurations, down its column
    cols = max(1, len(by_world))
    rows = max([1, *map(len, column.values())])
    fig, axes = plt.subplots(rows, cols, figsize=(6 * cols, 4.2 * rows), dpi=110, squeeze=False)
    used = set()
    for (w, s, t) in panels:
        ax = axes[column[w].index((w, s, t)), by_world.index(w)]
        used.add(ax)
        keys = sorted(k for k in summary if k[:3] == (w, s, t))
        for planner, (colour, marker) in _PLANNER_STYLE.items():
            pts = [(k[3], summary[k][planner]) for k in keys if planner in summary[k]]
            if not pts:
                continue
            b = [x for x, _ in pts]
            ax.errorbar(b, [c["mean"] for _, c in pts], yerr=[c["std"] for _, c in pts], color=colour, marker=marker,
                        capsize=3, lw=1.2, label=planner)
            hollow = [(x, c["mean"]) for x, c in pts if not c["complete"]]
            if hollow:
                ax.scatter(*zip(*hollow), s=90, facecolor="none", edgecolor=colour, zorder=5,
                           label=f"{planner}: stopped at cap")
        ax.set_title(f"{w}: {'tour' if s == t else 'non-tour'} {s} -> {t}", fontsize=10)
        ax.set_xlabel("budget B [m]")
        ax.set_ylabel("best path MI [nats]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    for ax in axes.ravel():
        if ax not in used:  # a column shorter than the longest
            ax.set_visible(False)
    fig.tight_layout()
    return _save(fig, out)


def plot_bench_runtime(summary: dict, out: str | Path) -> Path:
    """Mean wall time per planner and world, log scale (the paper's Fig. 13)."""
    out = Path(out)
    worlds = sorted({k[0] for k in summary})
    planners = [p for p in _PLANNER_STYLE if any(p in c for c in summary.values())]
    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=110)
    width = 0.8 / max(1, len(planners))
    for i, planner in enumerate(planners):
        vals = [np.mean([c[planner]["wall_s"] for k, c in summary.items() if k[0] == w and planner in c] or [np.nan])
                for w in worlds]
        ax.bar(np.arange(len(worlds)) + (i - (len(planners) - 1) / 2) * width, vals, width,
               color=_PLANNER_STYLE[planner][0], label=planner)
    ax.set_xticks(np.arange(len(worlds)), worlds)
    ax.set_yscale("log")
    ax.set_ylabel("mean wall time per run [s]")
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, out)


def _save(fig, out: Path) -> Path:
    """``fig`` as a PNG at ``out`` (``files.replacing``); never over a world's own files."""
    try:
        check_not_world_file(out)
    except UserError:
        plt.close(fig)
        raise
    try:
        with replacing(out, "wb") as fh:  # (it makes the folder)
            fig.savefig(fh, format="png")
    except OSError as e:
        raise UserError(f"cannot write {out}: {e.strerror}") from None
    finally:
        plt.close(fig)
    return out
