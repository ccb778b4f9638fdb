"""The ``robot-ipp`` command: thin subcommands over the library functions.

Known errors (UserError) print one line and exit 2; Ctrl-C exits 130 without a traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from robot_ipp import __version__
from robot_ipp.errors import UserError


class _Parser(argparse.ArgumentParser):
    """argparse that reports a usage error in one line."""

    def error(self, message):
        raise UserError(f"{message} (see `{self.prog} --help`)")


def _ids(text: str) -> list[int]:
    try:
        ids = [int(t) for t in text.replace(" ", "").split(",") if t != ""]
    except ValueError:
        raise UserError(f"--path must be comma-separated vertex ids such as 0,1,3,1,0, got '{text}'") from None
    if not ids:
        raise UserError("the path is empty; give at least one vertex id, e.g. --path 0,1,0")
    return ids


def _points(text: str | None, what: str) -> np.ndarray | None:
    if text is None:
        return None
    try:
        pts = np.array([[float(c) for c in p.split(",")] for p in text.split(";") if p.strip()])
    except ValueError:
        pts = np.zeros((0, 3))
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) == 0:
        raise UserError(f"{what} must be 'x,y;x,y;...' in metres, got '{text}'")
    return pts


def _emit(obj: dict, as_json: bool, human: str) -> None:
    print(json.dumps(obj) if as_json else human)


# ---------------------------------------------------------------------------------- world


def cmd_world_list(args) -> None:
    from robot_ipp.world import WORLDS_DIR, list_worlds

    names = list_worlds()
    if args.json:
        print(json.dumps(names))
    else:
        print("\n".join(names) if names else f"no worlds in {WORLDS_DIR}")


def cmd_world_show(args) -> None:
    from robot_ipp.reward import world_kernel
    from robot_ipp.world import load_world

    world = load_world(args.name)
    kernel = world_kernel(world, args.kernel)
    out = world.to_json()
    out["kernel"] = kernel.to_json()
    human = (f"{world.name}: {world.n_vertices} vertices, {len(world.edges)} edges, d = {world.sample_interval} m, "
             f"{len(world.access_points)} access points, {len(world.pilot)} pilot locations\n"
             f"kernel: {kernel.name}, variance {kernel.variance:.4g} dB^2, lengthscale {kernel.lengthscale:.4g} m, "
             f"noise {kernel.noise_variance:.4g} dB^2\n{world.description}")
    _emit(out, args.json, human)


def cmd_world_render(args) -> None:
    from robot_ipp.field import RSSField
    from robot_ipp.plots import map_grid, render_map
    from robot_ipp.reward import entropy_of_variance, pilot_posterior, world_kernel
    from robot_ipp.world import load_world

    world = load_world(args.name)
    pts, _, _ = map_grid(world)
    layer, label = None, ""
    if args.layer == "entropy":
        kernel = world_kernel(world, args.kernel)
        _, var = pilot_posterior(world, kernel).predict(pts, full_cov=False)
        layer, label = entropy_of_variance(var, kernel.noise), "posterior entropy given pilot data [nats]"
    elif args.layer == "rss":
        rss = RSSField(world).value(pts)
        if args.ap == "max":
            layer, label = rss.max(axis=1), "strongest AP RSS [dBm]"
        else:
            try:
                j = int(args.ap)
                layer = rss[:, j]
            except (ValueError, IndexError):
                raise UserError(f"--ap must be 'max' or an AP index 0-{len(world.access_points) - 1}") from None
            label = f"RSS of AP {j} [dBm]"
    out = render_map(world, args.out, layer=layer, layer_label=label, cmap="magma" if args.layer == "entropy" else "viridis")
    print(f"wrote {out}")


def cmd_world_build(args) -> None:
    from robot_ipp.world import BuildParams, build_world

    origin = (0.0, 0.0) if args.origin is None else tuple(_points(args.origin, "--origin")[0])
    params = BuildParams(spacing=args.spacing, clearance=args.clearance, diagonal=args.diagonal,
                         sample_interval=args.sample_interval, n_aps=args.n_aps, n_pilot=args.n_pilot)
    if not (args.sample_interval > 0):
        raise UserError(f"--sample-interval must be > 0 m, got {args.sample_interval}")
    world = build_world(args.floorplan, args.scale, args.out, params, np.random.default_rng(args.seed), origin=origin,
                        access_points=_points(args.aps, "--aps"), pilot=_points(args.pilot, "--pilot"), name=args.name)
    print(f"wrote {Path(args.out) / 'world.json'}: {world.n_vertices} vertices, {len(world.edges)} edges, "
          f"{len(world.access_points)} access points, {len(world.pilot)} pilot locations")


# --------------------------------------------------------------------------------- reward


def cmd_reward(args) -> None:
    from robot_ipp.reward import RewardModel
    from robot_ipp.world import load_world

    world = load_world(args.world)
    path = _ids(args.path)
    cost = world.check_path(path)
    model = RewardModel.for_world(world, args.kernel)
    mi = model.f_direct(path)
    n = len(model.samples(path))
    _emit({"mi": mi, "cost": cost, "n_samples": n}, args.json,
          f"f_D = {mi:.6f} nats over {n} samples, cost {cost:.2f} m ({world.name}, {model.kernel.name} kernel)")


# ----------------------------------------------------------------------------------- plan

CURVE_FIELDS = ("epoch", "episodes", "avg_reward", "valid_frac", "best_mi", "epsilon", "wall_s")


def write_curve_csv(path: Path, rows: list[dict]) -> None:
    import csv

    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w", newline="") as fh:
        wr = csv.DictWriter(fh, fieldnames=CURVE_FIELDS, extrasaction="ignore")
        wr.writeheader()
        wr.writerows(rows)
    tmp.replace(path)


def curve_path(plan_path: Path) -> Path:
    """The learning curve written beside a plan: runs/x/plan.json -> runs/x/plan.curve.csv."""
    return plan_path.with_name(plan_path.stem + ".curve.csv")


class _StopFlag:
    """First Ctrl-C asks the planner to stop at the next safe point; a second one aborts."""

    def __init__(self):
        self.set = False

    def __call__(self) -> bool:
        return self.set

    def __enter__(self):
        import signal

        def handler(signum, frame):
            if self.set:
                raise KeyboardInterrupt
            self.set = True
            print("\nrobot-ipp: stopping after this round (Ctrl-C again to abort)", file=sys.stderr)

        self._old = signal.signal(signal.SIGINT, handler)
        return self

    def __exit__(self, *exc):
        import signal

        signal.signal(signal.SIGINT, self._old)
        return False


def _progress_bar(quiet: bool, planner: str):
    if quiet:
        return None, None
    from tqdm import tqdm

    bar = tqdm(unit="ep" if planner.startswith("rl") else "walk", dynamic_ncols=True, file=sys.stderr, smoothing=0.1)

    def progress(done: int, total: int, stats: dict) -> None:
        if total and bar.total != total:
            bar.total = total
        bar.update(done - bar.n)
        bar.set_postfix({k: (f"{v:.4f}" if isinstance(v, float) else v) for k, v in stats.items()}, refresh=False)

    return bar, progress


def cmd_plan(args) -> None:
    import time

    from robot_ipp.planners import Problem, get_planner, make_options, run_planner
    from robot_ipp.reward import RewardModel, world_kernel
    from robot_ipp.world import load_world, write_json_atomic

    get_planner(args.planner)
    world = load_world(args.world)
    kernel = world_kernel(world, args.kernel)
    problem = Problem(RewardModel(world, kernel), args.start, args.end, args.budget)
    out = Path(args.out) if args.out else None
    with _StopFlag() as stop:
        opts = make_options(args.planner, episodes=args.episodes, device=args.device, checkpoint=args.checkpoint,
                            resume=args.resume, time_limit=args.time_limit, stop=stop)
        bar, progress = _progress_bar(args.quiet, args.planner)
        t0 = time.perf_counter()
        try:
            res = run_planner(args.planner, problem, np.random.default_rng(args.seed), opts, progress)
        finally:
            if bar is not None:
                bar.close()
    if res.extra.get("interrupted"):
        where = f"; checkpoint {args.checkpoint}, continue with --resume {args.checkpoint}" if args.checkpoint else ""
        print(f"robot-ipp: interrupted after {res.episodes} episodes{where}", file=sys.stderr)
        raise SystemExit(130)
    plan = {
        "planner": args.planner, "world": world.name, "start": args.start, "end": args.end, "budget": args.budget,
        "path": res.path, "mi": res.mi, "cost": res.cost, "episodes": res.episodes, "wall_s": res.wall_s,
        "seed": args.seed, "kernel": {"preset": args.kernel or world.kernel.get("default", "fitted"), **kernel.to_json()},
        "world_dir": str(world.root), "n_samples": len(problem.model.samples(res.path)),
    }
    for key in ("complete", "walks", "exploration"):
        if key in res.extra:
            plan[key] = res.extra[key]
    if out is not None:
        write_json_atomic(out, plan)
        if res.extra.get("curve"):
            write_curve_csv(curve_path(out), res.extra["curve"])
    human = (f"{args.planner} on {world.name} <{args.start}, {args.end}, {args.budget:g} m>: f_D = {res.mi:.6f} nats, "
             f"cost {res.cost:.2f} m, {len(res.path)} vertices, {time.perf_counter() - t0:.1f} s\npath: "
             + ",".join(map(str, res.path)) + (f"\nwrote {out}" if out else ""))
    _emit(plan, args.json, human)


def cmd_curves(args) -> None:
    import csv

    from robot_ipp.plots import plot_curves

    runs = []
    for item in args.runs:
        p = Path(item)
        files = sorted(p.glob("*.curve.csv")) if p.is_dir() else [p]
        if not files or not all(f.is_file() for f in files):
            raise UserError(f"no learning curve (*.curve.csv) in {item}; pass run folders written by `robot-ipp plan --out`")
        for f in files:
            try:
                with f.open() as fh:
                    rows = [{k: float(v) for k, v in r.items()} for r in csv.DictReader(fh)]
            except (ValueError, KeyError, TypeError):
                raise UserError(f"{f} is not a learning-curve CSV (columns {', '.join(CURVE_FIELDS)})") from None
            label = f.name.removesuffix(".curve.csv")
            plan_file = f.with_name(label + ".json")
            if plan_file.is_file():
                try:
                    meta = json.loads(plan_file.read_text())
                    label = f"{meta['planner']} B={meta['budget']:g}"
                except (ValueError, KeyError, TypeError):
                    pass
            runs.append((label, rows))
    out = plot_curves(runs, args.out)
    print(f"wrote {out}")


# ---------------------------------------------------------------------------------- parser


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="robot-ipp", description="Informative path planning for mobile WiFi sensing.")
    p.add_argument("--version", action="version", version=f"robot-ipp {__version__}")
    sub = p.add_subparsers(dest="cmd", required=True, parser_class=_Parser)

    def kernel_opt(q):
        q.add_argument("--kernel", choices=("paper", "fitted"), default=None,
                       help="kernel preset: the paper's values or a fit to the pilot data (default: the world's)")

    w = sub.add_parser("world", help="list, show, render or build worlds")
    wsub = w.add_subparsers(dest="world_cmd", required=True, parser_class=_Parser)
    q = wsub.add_parser("list", help="names of the shipped worlds")
    q.add_argument("--json", action="store_true")
    q.set_defaults(func=cmd_world_list)
    q = wsub.add_parser("show", help="a world's graph, sampling interval, kernel, pilot and APs")
    q.add_argument("name", help="shipped world name or world folder")
    q.add_argument("--json", action="store_true")
    kernel_opt(q)
    q.set_defaults(func=cmd_world_show)
    q = wsub.add_parser("render", help="top-down PNG: walls, graph and ids, APs, pilot, a field layer")
    q.add_argument("name")
    q.add_argument("--out", default=None, help="PNG path (default: recordings/NAME.png)")
    q.add_argument("--layer", choices=("entropy", "rss", "none"), default="entropy",
                   help="colour layer: posterior entropy from pilot data, ground-truth RSS, or none")
    q.add_argument("--ap", default="max", help="with --layer rss: AP index, or 'max' for the strongest AP")
    kernel_opt(q)
    q.set_defaults(func=cmd_world_render)
    q = wsub.add_parser("build", help="turn a floor-plan image into a world folder")
    q.add_argument("--floorplan", required=True, help="image, walls dark on light (black = heavy, grey = light)")
    q.add_argument("--scale", type=float, required=True, help="metres per pixel")
    q.add_argument("--spacing", type=float, default=2.0, help="vertex grid pitch [m]")
    q.add_argument("--origin", default=None, help="x,y [m] of the image's bottom-left corner (default 0,0)")
    q.add_argument("--clearance", type=float, default=0.35, help="least distance of vertices and edges from walls [m]")
    q.add_argument("--diagonal", action="store_true", help="also join diagonal neighbours")
    q.add_argument("--sample-interval", type=float, default=0.5, help="d [m]")
    q.add_argument("--aps", default=None, help="access points 'x,y;x,y;...' [m] (default: spread automatically)")
    q.add_argument("--n-aps", type=int, default=6)
    q.add_argument("--pilot", default=None, help="pilot locations 'x,y;...' [m] (default: random free points)")
    q.add_argument("--n-pilot", type=int, default=20)
    q.add_argument("--seed", type=int, default=0)
    q.add_argument("--name", default=None)
    q.add_argument("--out", required=True, help="world folder to write")
    q.set_defaults(func=cmd_world_build)

    from robot_ipp.planners import REGISTRY

    q = sub.add_parser("plan", help="plan the most informative path <start, end, budget>")
    q.add_argument("--world", required=True)
    q.add_argument("--start", type=int, required=True, help="v_s")
    q.add_argument("--end", type=int, required=True, help="v_t")
    q.add_argument("--budget", type=float, required=True, help="B [m]")
    q.add_argument("--planner", default="rl", help="one of: " + ", ".join(REGISTRY))
    q.add_argument("--episodes", type=int, default=None, help="RL training episodes (default 5000)")
    q.add_argument("--seed", type=int, default=0)
    q.add_argument("--out", default=None, help="write the plan JSON here (and its learning curve beside it)")
    q.add_argument("--json", action="store_true")
    q.add_argument("--quiet", action="store_true", help="no progress bar")
    q.add_argument("--device", default=None, help="torch device for RL: cpu (default) or cuda")
    q.add_argument("--checkpoint", default=None, help="RL: write checkpoints here (periodic and final)")
    q.add_argument("--resume", default=None, help="RL: continue the run saved in this checkpoint")
    q.add_argument("--time-limit", type=float, default=None, help="brute: stop after S seconds with the best so far")
    kernel_opt(q)
    q.set_defaults(func=cmd_plan)

    q = sub.add_parser("curves", help="plot learning curves of plan runs into one PNG")
    q.add_argument("runs", nargs="+", help="run folders (holding *.curve.csv) or curve CSV files")
    q.add_argument("--out", default="curves.png")
    q.set_defaults(func=cmd_curves)

    q = sub.add_parser("reward", help="f_D of a walk: MI, cost, number of samples")
    q.add_argument("--world", required=True)
    q.add_argument("--path", required=True, help="comma-separated vertex ids, e.g. 0,1,3,1,0")
    q.add_argument("--json", action="store_true")
    kernel_opt(q)
    q.set_defaults(func=cmd_reward)
    return p


def main(argv: list[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
        if getattr(args, "cmd", None) == "world" and args.world_cmd == "render" and args.out is None:
            args.out = str(Path("recordings") / f"{Path(args.name).name}.png")
        args.func(args)
    except UserError as e:
        print(f"robot-ipp: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("robot-ipp: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
