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
