"""The ``robot-ipp`` command: thin subcommands over the library functions.

Known errors (UserError) print one line and exit 2; Ctrl-C exits 130 without a traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from robot_ipp import __version__
from robot_ipp.errors import UserError, file_kind, no_file

if TYPE_CHECKING:
    from tqdm import tqdm


class _Parser(argparse.ArgumentParser):
    """argparse that reports a usage error in one line."""

    def error(self, message):
        raise UserError(f"{message} (see `{self.prog} --help`)")


def _parse_ids(text: str, flag: str, example: str) -> list[int]:
    tokens = text.replace(" ", "").split(",") if text.strip() else []
    try:
        if "" in tokens:  # "0,,1" or "0,1,": a missing id, not one to drop
            raise UserError(f"{flag} has an empty item in '{text}'; give comma-separated vertex ids such as {example}")
        return [int(t) for t in tokens]
    except ValueError:
        raise UserError(f"{flag} must be comma-separated vertex ids such as {example}, got '{text}'") from None


def _ids(text: str) -> list[int]:
    ids = _parse_ids(text, "--path", "0,1,3,1,0")
    if not ids:
        raise UserError("the path is empty; give at least one vertex id, e.g. --path 0,1,0")
    return ids


def _points(text: str | None, what: str) -> np.ndarray | None:
    """Points 'x,y;x,y;...' [m] of an optional flag: None when it was not given."""
    return None if text is None else _given_points(text, what)


def _given_points(text: str, what: str) -> np.ndarray:
    try:
        pts = np.array([[float(c) for c in p.split(",")] for p in text.split(";") if p.strip()])
    except ValueError:
        pts = np.zeros((0, 3))
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) == 0 or not np.isfinite(pts).all():
        raise UserError(f"{what} must be 'x,y;x,y;...' in metres (finite numbers), got '{text}'")
    return pts


def _seed(text: str) -> int:
    """argparse type of --seed: numpy's generators take a non-negative integer."""
    try:
        seed = int(text)
    except ValueError:
        seed = -1
    if seed < 0:
        raise argparse.ArgumentTypeError(f"must be a non-negative integer, got '{text}'")
    return seed


def _writable(path: str | Path, folder: bool = False, kind: str | None = None) -> Path:
    """``path`` (a file; with ``folder``, a folder), checked before any long work, so a bad --out
    is one line now and not a traceback after the work. A folder is made and removed in the
    nearest existing ancestor, so nothing is left behind. A stream that can be written (a device,
    a pipe, /dev/stdout: ``files.is_stream``) is enough: it is written in place. A link is
    checked as the file it names, which is what is written. A name must leave room below the file
    system's limit for the temporary name it is written under (a folder's: world build's staging
    folder). A world's own world.json or floor plan is never an output. ``kind`` (a key of
    errors.FILE_KINDS, or "a CSV table"): what is written; a file of another of those kinds
    already there (a recording, a checkpoint, ...) is not written over."""
    import os
    import tempfile

    from robot_ipp.files import TMP_EXTRA, is_stream, own_descriptor
    from robot_ipp.world import check_not_world_file

    if str(path) == "":
        raise UserError(f"an output path is empty; give the path of {'a folder' if folder else 'a file'}")
    p = Path(path)
    if not folder and str(path).endswith("/"):
        raise UserError(f"cannot write {path}: a path ending in / is a folder; give the path of a file")
    if not folder:
        check_not_world_file(p)
    stream = not folder and is_stream(p)
    there = file_kind(p) if kind is not None and os.path.isfile(p) and not stream else None
    if there is not None and there != kind:
        raise UserError(f"cannot write {p}: it is {there}, and this writes {kind}; give another path")
    if os.path.exists(p) and os.path.isdir(p) != folder and not stream:
        raise UserError(f"cannot write {p}: it is {'a file' if folder else 'a folder'}; give the path of "
                        f"{'a folder' if folder else 'a file'}")
    fd = None if folder else own_descriptor(p)
    if fd is not None:  # /dev/stdout and the like: the descriptor itself must be open for writing
        import fcntl

        try:
            writes = (fcntl.fcntl(fd, fcntl.F_GETFL) & os.O_ACCMODE) in (os.O_WRONLY, os.O_RDWR)
        except OSError:  # not open (a shell's >&-)
            writes = False
        if not writes:
            raise UserError(f"cannot write {p}: this process's descriptor {fd} is not open for writing")
        return p
    if stream and os.access(p, os.W_OK):
        return p
    q = Path(os.path.realpath(p)) if not folder and os.path.islink(p) else p  # a link is written through
    anc = q if folder else q.parent
    while not os.path.exists(anc) and anc != anc.parent:  # os.path: False, not an error, where a folder is unreadable
        anc = anc.parent
    shown = "the current folder" if str(anc) == "." else str(anc)
    if not os.path.isdir(anc):
        raise UserError(f"cannot write {p}: {shown} is a file, not a folder")
    try:
        most = os.pathconf(anc, "PC_NAME_MAX")
    except (OSError, ValueError):
        most = 255
    for part in q.parts:
        room = most - (TMP_EXTRA if part == q.name else 0)  # a file's temporary name, a world's staging folder
        size = len(os.fsencode(part))
        if size > room:
            why = "" if room == most else f" (the file system takes {most}, less room for a temporary name)"
            raise UserError(f"cannot write {p}: the name {part[:24]}... is {size} bytes long; the most here is "
                            f"{room}{why}; choose a shorter one")
    try:
        with tempfile.TemporaryDirectory(dir=anc):
            pass
    except OSError as e:
        raise UserError(f"cannot write {p}: cannot create files in {shown} ({e.strerror}); choose another path") from None
    return p


def _apart(outputs: dict[str, str | Path | None], inputs: dict[str, str | Path | None]) -> None:
    """One line when two outputs of a command name one file (one would be lost), or an output
    names one of its inputs (it would be written over); flags map to paths, None: not given."""
    import os

    seen: dict[str, str] = {}
    for flag, p in outputs.items():
        if p is not None:
            key = os.path.realpath(p)
            if key in seen:
                raise UserError(f"{seen[key]} and {flag} name the same file {p}; give each its own path")
            seen[key] = flag
    for flag, p in inputs.items():
        if p is not None and os.path.realpath(p) in seen:
            raise UserError(f"{seen[os.path.realpath(p)]} {p} is the input itself ({flag}); give another path "
                            "(it would be written over)")


def _load_world(name: str):
    """The world, its whole file checked: its field settings too, and the RSS they give at its
    vertices and pilot locations, though not every command uses the field (so that `run` does
    not plan for an hour before its simulation refuses them)."""
    from robot_ipp.field import RSSField
    from robot_ipp.world import load_world

    world = load_world(name)
    RSSField(world).value(np.vstack([world.vertices, world.pilot]))
    return world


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

    world = _load_world(args.name)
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

    world = _load_world(args.name)
    if args.ap is not None and args.layer != "rss":
        raise UserError(f"--ap {args.ap} picks the access point of --layer rss, not of --layer {args.layer}; "
                        "add --layer rss or drop --ap")
    _writable(args.out, kind="a PNG figure")
    pts, _, _ = map_grid(world)
    layer, label = None, ""
    if args.layer == "entropy":
        kernel = world_kernel(world, args.kernel)
        _, var = pilot_posterior(world, kernel).predict(pts, full_cov=False)
        layer, label = entropy_of_variance(var, kernel.noise), "posterior entropy given pilot data [nats]"
    elif args.layer == "rss":
        j = None if args.ap in (None, "max") else _ap_index(args.ap, len(world.access_points))  # before the field's work
        rss = RSSField(world).value(pts)
        if j is None:
            layer, label = rss.max(axis=1), "strongest AP RSS [dBm]"
        else:
            layer, label = rss[:, j], f"RSS of AP {j} [dBm]"
    out = render_map(world, args.out, layer=layer, layer_label=label, cmap="magma" if args.layer == "entropy" else "viridis")
    print(f"wrote {out}")


def _ap_index(text: str, n_aps: int) -> int:
    """`world render --ap`: an index of one of the world's ``n_aps`` access points, or one line."""
    try:
        j = int(text)
    except ValueError:
        j = -1
    if not 0 <= j < n_aps:
        raise UserError(f"--ap must be 'max' or an AP index 0-{n_aps - 1}")
    return j


def cmd_world_build(args) -> None:
    from robot_ipp.world import BuildParams, build_world

    origin = (0.0, 0.0) if args.origin is None else tuple(_given_points(args.origin, "--origin")[0])
    _writable(args.out, folder=True)
    _apart({"the world's floor plan": Path(args.out) / "floorplan.png"}, {"--floorplan": args.floorplan})
    if (Path(args.out) / "world.json").is_file() and not args.force:
        raise UserError(f"--out {args.out} already holds a world; pass --force to replace it, or choose another folder")
    params = BuildParams(spacing=args.spacing, clearance=args.clearance, diagonal=args.diagonal,
                         sample_interval=args.sample_interval, n_aps=args.n_aps, n_pilot=args.n_pilot)
    import math

    if not (args.scale > 0 and math.isfinite(args.scale)):  # build_world checks the rest of BuildParams
        raise UserError(f"--scale must be a finite number > 0 m per pixel, got {args.scale}")
    if args.n_aps < 1:
        raise UserError(f"--n-aps must be >= 1, got {args.n_aps}")
    if args.name is not None and not args.name.strip():
        raise UserError(f"--name must name the world, got {args.name!r}; leave it out to name it after --out's folder")
    pilot = _points(args.pilot, "--pilot")
    if (len(pilot) if pilot is not None else args.n_pilot) < 3:  # the world's default kernel is fitted to them
        raise UserError(f"a world needs at least 3 pilot locations to fit its kernel, got "
                        f"{len(pilot) if pilot is not None else args.n_pilot}")
    world = build_world(args.floorplan, args.scale, args.out, params, np.random.default_rng(args.seed), origin=origin,
                        access_points=_points(args.aps, "--aps"), pilot=pilot, name=args.name)
    print(f"wrote {Path(args.out) / 'world.json'}: {world.n_vertices} vertices, {len(world.edges)} edges, "
          f"{len(world.access_points)} access points, {len(world.pilot)} pilot locations")


# --------------------------------------------------------------------------------- reward


def cmd_reward(args) -> None:
    from robot_ipp.env import check_walk_samples
    from robot_ipp.reward import RewardModel

    world = _load_world(args.world)
    path = _ids(args.path)
    cost = world.check_path(path)
    check_walk_samples(world, cost, "--path, a walk of")
    model = RewardModel.for_world(world, args.kernel)
    mi = model.f_direct(path)
    n = len(model.samples(path))
    _emit({"mi": mi, "cost": cost, "n_samples": n}, args.json,
          f"f_D = {mi:.6f} nats over {n} samples, cost {cost:.2f} m ({world.name}, {model.kernel.name} kernel)")


# ----------------------------------------------------------------------------------- plan

CURVE_FIELDS = ("epoch", "episodes", "avg_reward", "valid_frac", "best_mi", "epsilon", "wall_s")


def write_curve_csv(path: Path, rows: list[dict]) -> None:
    import csv

    from robot_ipp.files import replacing

    with replacing(path, newline="") as fh:
        wr = csv.DictWriter(fh, fieldnames=CURVE_FIELDS, extrasaction="ignore")
        wr.writeheader()
        wr.writerows(rows)


def _is_learning_curve(path: Path) -> bool:
    """Whether ``path`` is a regular file whose header is a learning curve's (CURVE_FIELDS)."""
    import os

    try:
        if not os.path.isfile(path):
            return False
        with open(path, newline="") as fh:
            return fh.readline().rstrip("\r\n") == ",".join(CURVE_FIELDS)
    except (OSError, UnicodeDecodeError):
        return False


def curve_path(plan_path: Path) -> Path:
    """The learning curve written beside a plan: runs/x/plan.json -> runs/x/plan.curve.csv."""
    return plan_path.with_name(plan_path.stem + ".curve.csv")


class _StopFlag:
    """First Ctrl-C asks the planner to stop at the next safe point; a second one aborts.
    ``graceful`` False (a planner that never asks whether to stop): the first one aborts."""

    def __init__(self, signals: tuple[str, ...] = ("SIGINT",), graceful: bool = True):
        self.set = False
        self.signals = signals
        self.graceful = graceful

    def __call__(self) -> bool:
        return self.set

    def __enter__(self):
        import signal

        def handler(signum, frame):
            if self.set or not self.graceful:
                raise KeyboardInterrupt
            self.set = True
            print("\nrobot-ipp: stopping at the next safe point (Ctrl-C again to abort)", file=sys.stderr)

        # (a signal ignored by whoever started us stays ignored)
        self._old = {name: signal.signal(getattr(signal, name), handler) for name in self.signals
                     if signal.getsignal(getattr(signal, name)) is not signal.SIG_IGN}
        return self

    def __exit__(self, *exc):
        import signal

        for name, old in self._old.items():
            signal.signal(getattr(signal, name), old)
        return False


class _LazyBar:
    """A tqdm bar that appears with the first progress report (so a run that fails its checks
    prints its one error line and no empty bar), with that report's total from its first line."""

    def __init__(self, unit: str):
        self.unit = unit
        self.bar: tqdm | None = None

    def __call__(self, done: int, total: int, stats: dict) -> None:
        if self.bar is None:
            from tqdm import tqdm

            self.bar = tqdm(total=total or None, unit=self.unit, dynamic_ncols=True, file=sys.stderr, smoothing=0.1)
        bar = self.bar
        if total and bar.total != total:
            bar.total = total
        bar.update(done - bar.n)
        bar.set_postfix({k: (f"{v:.4f}" if isinstance(v, float) else v) for k, v in stats.items()}, refresh=False)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _no_bar(quiet: bool) -> bool:
    """No progress bar: asked for (--quiet), or stderr closed by the shell (None)."""
    return quiet or sys.stderr is None


def _progress_bar(quiet: bool, unit: str):
    """A bar counting ``unit`` ("ep": episodes, "walk": walks) and its progress callback."""
    if _no_bar(quiet):
        return None, None
    bar = _LazyBar(unit)
    return bar, bar


def _plan_options(args) -> dict:
    """The planner options given on the command line (None: not given)."""
    from robot_ipp.planners import PLAN_OPTIONS

    return {k: getattr(args, k, None) for k in PLAN_OPTIONS}


def cmd_plan(args, loaded=None) -> None:
    """`robot-ipp plan`; ``loaded``: (world, kernel) of ``args.world`` and ``args.kernel``, when
    the caller (`run`) has loaded and checked them already."""
    import os
    import time

    from robot_ipp.files import is_stream
    from robot_ipp.planners import (
        Problem,
        check_options_apply,
        climb_on_top,
        get_planner,
        make_options,
        run_planner,
        stops_when_asked,
    )
    from robot_ipp.reward import RewardModel, world_kernel
    from robot_ipp.world import write_json_atomic

    given = _plan_options(args)
    check_options_apply(args.planner, given)  # (an unknown planner is one line here too)
    trains = get_planner(args.planner).trains
    if loaded is None:
        world = _load_world(args.world)
        kernel = world_kernel(world, args.kernel)
    else:
        world, kernel = loaded
    problem = Problem(RewardModel(world, kernel), args.start, args.end, args.budget)
    out = _writable(args.out, kind="a JSON file") if args.out is not None else None
    if args.checkpoint is not None:
        _writable(args.checkpoint, kind="a checkpoint")
    curve = curve_path(out) if out is not None and not is_stream(out) else None  # (none beside /dev/null)
    if curve:
        if trains:  # only an RL plan writes one; the others remove an earlier plan's
            _writable(curve, kind="a CSV table")
        if os.path.lexists(curve) and not _is_learning_curve(curve):  # it is written over, or removed
            raise UserError(f"{curve} is there and is not a learning curve (a CSV of {', '.join(CURVE_FIELDS[:3])}, "
                            "...); move it, or give --out another name")
    _apart({"--out": out, "its learning curve": curve, "--checkpoint": args.checkpoint},
           {"--init-from": getattr(args, "init_from", None)})
    _apart({"--out": out, "its learning curve": curve}, {"--resume": args.resume})  # --checkpoint may be it: it goes on
    with _StopFlag(signals=("SIGINT", "SIGTERM"), graceful=stops_when_asked(args.planner)) as stop:
        # --polish alone climbs on top of the episodes
        opts = make_options(args.planner, **climb_on_top(given), stop=stop)
        bar, progress = _progress_bar(args.quiet, "ep" if trains else "walk")
        t0 = time.perf_counter()
        try:
            res = run_planner(args.planner, problem, np.random.default_rng(args.seed), opts, progress)
        finally:
            if bar is not None:
                bar.close()
    if res.extra.get("interrupted"):
        where = (f"; checkpoint {args.checkpoint}, continue with --resume {args.checkpoint}"
                 if args.checkpoint and trains else "")  # the policy planner keeps none
        done = (f"{res.extra['polish']['trials']} climbing trials" if args.planner == "policy"
                else f"{res.episodes} episodes")
        print(f"robot-ipp: interrupted after {done}{where}; no plan was written", file=sys.stderr)
        raise SystemExit(130)
    seed = args.seed
    if getattr(args, "resume", None) and res.extra.get("seed") is not None:  # the seed the resumed run began with
        seed = res.extra["seed"]
        if seed != args.seed:
            print(f"robot-ipp: the run resumed from {args.resume} began with --seed {seed}; the plan records that seed "
                  f"(a resumed run draws from its checkpoint, not from --seed {args.seed})", file=sys.stderr)
    plan = {
        "planner": args.planner, "world": world.name, "start": args.start, "end": args.end, "budget": args.budget,
        "path": res.path, "mi": res.mi, "cost": res.cost, "episodes": res.episodes, "effort": res.effort,
        "wall_s": res.wall_s,
        "seed": seed, "kernel": {"preset": args.kernel or world.kernel.get("default", "fitted"), **kernel.to_json()},
        "world_dir": str(world.root), "n_samples": len(problem.model.samples(res.path)),
    }
    for key in ("complete", "walks", "exploration", "evaluations", "walks_scored", "polish", "climb_s"):
        if key in res.extra:
            plan[key] = res.extra[key]
    if out is not None:
        write_json_atomic(out, plan)
        if curve and res.extra.get("curve"):
            write_curve_csv(curve, res.extra["curve"])
        elif curve:  # an earlier plan's curve beside it would be read (and labelled) as this plan's
            curve.unlink(missing_ok=True)
    human = (f"{args.planner} on {world.name} <{args.start}, {args.end}, {args.budget:g} m>: f_D = {res.mi:.6f} nats, "
             f"cost {res.cost:.2f} m, {len(res.path)} vertices, {time.perf_counter() - t0:.1f} s\npath: "
             + ",".join(map(str, res.path)) + (f"\nwrote {out}" if out else ""))
    _emit(plan, args.json, human)


def cmd_curves(args) -> None:
    import csv

    from robot_ipp.plots import plot_curves

    _writable(args.out, kind="a PNG figure")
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
                if not rows or not set(CURVE_FIELDS) <= set(rows[0]):
                    raise ValueError(f)
            except (ValueError, KeyError, TypeError, UnicodeDecodeError):
                raise UserError(f"{f} is not a learning-curve CSV (a header of {', '.join(CURVE_FIELDS)} and a row "
                                "of numbers per epoch)") from None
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


# ------------------------------------------------------------------------ mission commands



def read_plan(path: str | Path):
    """A plan JSON written by `robot-ipp plan`, checked against its world: (plan, world, kernel)."""
    from robot_ipp.planners import check_plan
    from robot_ipp.reward import world_kernel

    path = Path(path)
    if not path.is_file():
        raise UserError(f"{no_file(path, 'plan file')}; give the plan JSON that `robot-ipp plan ... --out` writes")
    try:
        plan = json.loads(path.read_text())
    except (ValueError, UnicodeDecodeError):
        raise UserError(f"plan file {path} is not valid JSON; was it truncated?") from None
    world, _ = check_plan(plan, str(path))
    kernel = world_kernel(world, (plan.get("kernel") or {}).get("preset"))
    return plan, world, kernel


def _versions() -> dict:
    import platform
    from importlib.metadata import PackageNotFoundError, version

    out = {"robot_ipp": __version__, "python": platform.python_version()}
    for pkg in ("numpy", "scipy", "pybullet", "mcap", "foxglove-schemas-protobuf", "torch"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def mission_params(args):
    import math

    for flag, v in (("--max-speed", args.max_speed), ("--timeout", args.timeout)):  # before the simulator is imported
        if v is not None and not (v > 0 and math.isfinite(v)):
            raise UserError(f"{flag} must be a positive finite number, got {v}")
    from robot_ipp.sim.follower import FollowerParams
    from robot_ipp.sim.mission import MissionParams

    return MissionParams(robot=args.robot, follower=args.follower, timeout_s=args.timeout,
                         follow=FollowerParams(max_speed=args.max_speed))


def simulate_plan(plan: dict, world, kernel, out: Path, seed: int, params, quiet: bool, plan_bytes: bytes):
    """Drive ``plan`` in pybullet and record it to ``out`` (MCAP); returns the MissionResult."""
    from tqdm import tqdm

    from robot_ipp.field import RSSField
    from robot_ipp.log import McapRecorder
    from robot_ipp.sim.mission import run_mission
    from robot_ipp.sim.physics import robot_spec

    if out.suffix != ".mcap":
        raise UserError(f"the recording must be a .mcap file, got {out}")
    field = RSSField(world)
    spec = robot_spec(params.robot)
    meta = {"mission": {
        "world": world.name, "world_dir": str(world.root), "start": plan["start"], "end": plan["end"],
        "budget": plan["budget"], "planner": plan["planner"], "planned_mi": plan["mi"], "seed": seed,
        "robot": spec.name, "follower": params.follower, "max_speed": params.follow.max_speed,
        "sample_interval": world.sample_interval, "field_seed": field.seed,
        "distance": "ground truth: forward component of the simulator's base-link motion, integrated at 240 Hz",
        "kernel": plan.get("kernel", {}), "versions": _versions()}}
    atts = {"world.json": ("application/json", (world.root / "world.json").read_bytes()),
            "robot.urdf": ("application/xml", spec.urdf.read_bytes()),
            "plan.json": ("application/json", plan_bytes)}
    wp = world.vertices[np.asarray(plan["path"], dtype=int)]
    length = world.check_path(plan["path"])
    rec = McapRecorder(out, meta, atts)
    bar = None if _no_bar(quiet) else tqdm(
        total=round(length / params.follow.max_speed * 1.3 + 1), unit="sim-s", file=sys.stderr, dynamic_ncols=True,
        desc="simulate")

    def progress(t, timeout):
        if bar is not None:
            bar.total = max(bar.total, int(t) + 1)
            bar.update(int(t) - bar.n)

    with _StopFlag(signals=("SIGINT", "SIGTERM")) as stop:
        try:
            res = run_mission(world, wp, field, kernel, np.random.default_rng([seed, 5]), params, rec, stop,
                              path=[int(v) for v in plan["path"]], progress=progress)
        except BaseException as e:  # broke off (a second Ctrl-C, a full disk, a bug): keep any older recording
            try:
                rec.close(move=False)
            except OSError:
                pass
            if bar is not None:
                bar.close()
            if isinstance(e, KeyboardInterrupt):
                print(f"robot-ipp: interrupted; the recording so far is in {rec.where}", file=sys.stderr)
                raise SystemExit(130) from None
            if isinstance(e, OSError):
                raise UserError(f"cannot write the recording ({e.strerror}); what was written is in {rec.where}") from None
            raise
        rec.close()
        if bar is not None:
            bar.close()
    return res


def _mission_line(res, out: Path) -> str:
    return (f"mission {res.status}{': ' + res.reason if res.reason else ''}; {res.distance_m:.2f} m in "
            f"{res.duration_s:.1f} s simulated ({res.real_time_factor:.0f}x real time), {len(res.samples)} samples; "
            f"wrote {out}")


def cmd_simulate(args) -> None:
    plan, world, kernel = read_plan(args.plan)
    _apart({"--out": args.out}, {"--plan": args.plan})
    out = _writable(args.out, kind="an MCAP recording")
    res = simulate_plan(plan, world, kernel, out, args.seed, mission_params(args), args.quiet, Path(args.plan).read_bytes())
    print(_mission_line(res, out))
    if res.status == "interrupted":
        raise SystemExit(130)
    if res.status != "completed":
        raise SystemExit(1)


def cmd_inspect(args) -> None:
    from robot_ipp.log import read_run

    _apart({"--csv": args.csv, "--render": args.render}, {"recording": args.recording})
    if args.render is not None:
        _writable(args.render, kind="a PNG figure")
    if args.csv is not None:
        _writable(args.csv, kind="a CSV table")
    run = read_run(args.recording)
    st = run.status or {}
    info = {"recording": str(run.path), "topics": run.topics, "duration_s": run.duration_s,
            "distance_m": st.get("distance_m"), "n_samples": int(len(run.samples_xy)),
            "status": st.get("status", "unknown (no /mission/status)"), "reason": st.get("reason", ""),
            "metadata": sorted(run.metadata), "attachments": sorted(run.attachments)}
    if args.csv:
        import csv

        from robot_ipp.files import replacing

        k = run.samples_rss.shape[1] if run.samples_rss.size else 0
        with replacing(args.csv, newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["index", "t_s", "x_m", "y_m", "distance_m"] + [f"rss_ap{j}_dbm" for j in range(k)])
            for i in range(len(run.samples_xy)):
                w.writerow([i, f"{run.samples_t[i]:.6f}", f"{run.samples_xy[i, 0]:.4f}", f"{run.samples_xy[i, 1]:.4f}",
                            f"{run.samples_distance[i]:.4f}"] + [f"{v:.3f}" for v in run.samples_rss[i]])
        info["csv"] = args.csv
    if args.render:
        from robot_ipp.plots import render_map
        from robot_ipp.validate import world_of_run

        world, plan = world_of_run(run)
        info["render"] = str(render_map(world, args.render, path=plan["path"], points=run.samples_xy,
                                        trajectory=run.pose_xy, ids=False,
                                        title=f"{world.name}: {plan['planner']} <{plan['start']}, {plan['end']}, "
                                              f"{plan['budget']:g} m>, {info['status']}"))
    if args.json:
        print(json.dumps(info))
        return
    print(f"{run.path}: {info['status']}{' (' + info['reason'] + ')' if info['reason'] else ''}")
    dist = f"{info['distance_m']:.2f} m" if info["distance_m"] is not None else "?"
    print(f"duration {run.duration_s:.1f} s, distance {dist}, {info['n_samples']} samples")
    for topic, n in sorted(run.topics.items()):
        print(f"  {topic:18} {n:7d}")
    print(f"metadata: {', '.join(info['metadata'])}; attachments: {', '.join(info['attachments'])}")
    for key in ("csv", "render"):
        if key in info:
            print(f"wrote {info[key]}")


def cmd_recover(args) -> None:
    from robot_ipp.log import recover

    c = recover(args.broken, _writable(args.out, kind="an MCAP recording"))
    note = "the input was complete" if c["complete"] else "cut at the last complete chunk"
    print(f"recovered {c['messages']} messages on {c['channels']} channels, {c['attachments']} attachments, "
          f"{c['metadata']} metadata records ({note}); wrote {args.out}")


def _validate(recording: Path, seed: int, png: Path | None) -> dict:
    from robot_ipp.log import read_run
    from robot_ipp.validate import validate_run

    return validate_run(read_run(recording), png, seed)


def cmd_validate(args) -> None:
    from robot_ipp.validate import summary_lines

    rec = Path(args.recording)
    png = Path(args.png) if args.png else rec.with_suffix(".validation.png")
    _apart({"--png": png}, {"recording": rec})
    _writable(png, kind="a PNG figure")
    report = _validate(rec, args.seed, png)
    if args.json:
        print(json.dumps(report))
    else:
        print("\n".join(summary_lines(report) + [f"wrote {report['png']}"]))


def cmd_run(args) -> None:
    import contextlib
    import io

    from robot_ipp.env import check_problem
    from robot_ipp.log import check_no_part
    from robot_ipp.planners import check_options_apply
    from robot_ipp.reward import world_kernel
    from robot_ipp.validate import summary_lines
    from robot_ipp.world import write_json_atomic

    check_options_apply(args.planner, _plan_options(args))  # bad input is one line before the first progress line
    world = _load_world(args.world)  # once: the plan step and the simulation use it as it is
    check_problem(world, args.start, args.end, args.budget)
    kernel = world_kernel(world, args.kernel)
    name = args.name
    if name is None:  # another seed is another run, not this one again
        name = (f"{Path(args.world).name}_{args.start}_{args.end}_B{args.budget:g}_{args.planner}"
                + (f"_s{args.seed}" if args.seed else ""))
    if args.name is not None and (Path(name).name != name or name in ("", ".", "..")):
        raise UserError(f"--name must be a folder name inside --out-dir, not a path; got '{name}'")
    folder = _writable(Path(args.out_dir) / name, folder=True)
    plan_path = folder / "plan.json"
    rec = folder / "mission.mcap"
    for inner, kind in ((plan_path, "a JSON file"), (rec, "an MCAP recording"), (folder / "validation.json", "a JSON file"),
                        (folder / "validation.png", "a PNG figure")):  # each now, not after the planning
        _writable(inner, kind=kind)
    check_no_part(rec)
    params = mission_params(args)
    say = (lambda *a: None) if args.json else (lambda *a: print(*a, file=sys.stderr, flush=True))
    say(f"[1/3] planning with {args.planner} on {args.world} <{args.start}, {args.end}, {args.budget:g} m>")
    plan_args = argparse.Namespace(**{**vars(args), "out": str(plan_path), "json": False, "time_limit": None,
                                      "checkpoint": None, "resume": None, "polish": None, "polish_share": None,
                                      "polish_from": None, "polish_shift": None, "polish_fresh": None,
                                      "polish_distinct": None, "polish_anneal": None, "imitate_elites": None,
                                      "go_explore": None})
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        cmd_plan(plan_args, (world, kernel))
    say(buf.getvalue().strip())
    for stale in ("validation.json", "validation.png"):  # an earlier run's, of another plan now
        (folder / stale).unlink(missing_ok=True)
    plan = json.loads(plan_path.read_text())  # as cmd_plan wrote it, of this world and kernel
    say(f"[2/3] driving the plan in pybullet ({params.robot}, {params.follower} follower)")
    res = simulate_plan(plan, world, kernel, rec, args.seed, params, args.quiet, plan_path.read_bytes())
    say(_mission_line(res, rec))
    if res.status == "interrupted":
        raise SystemExit(130)
    say("[3/3] re-estimating the GP from pilot + collected samples")
    report = _validate(rec, args.seed, folder / "validation.png")
    report["recording"] = str(rec)
    report["plan"] = str(plan_path)
    write_json_atomic(folder / "validation.json", report)
    if args.json:
        print(json.dumps(report))
    else:
        print("\n".join([f"robot-ipp run: {rec}"] + summary_lines(report)
                        + [f"wrote {plan_path}, {folder / 'validation.json'}, {report['png']}"]))
    if res.status != "completed":
        raise SystemExit(1)


# ---------------------------------------------------------------------------------- bench


def _run_bench(args, desc: str, out: Path, total: int, run) -> None:
    """A bench sweep under a progress bar: ``run(on_done)`` -> (rows, paths, meta); Ctrl-C or
    SIGTERM (a scheduler's stop) keeps the finished runs, stops the workers and exits 130; then
    the summary line and the table."""
    from tqdm import tqdm

    _writable(out, folder=True)
    bar = None if _no_bar(args.quiet) else tqdm(total=total, unit="run", dynamic_ncols=True, desc=desc)
    counts = {"read back": 0, "computed": 0}

    def on_done(row, computed):
        counts["computed" if computed else "read back"] += 1
        if bar is not None:
            bar.update(1)
            bar.set_postfix_str(f"{row.get('init') or row['planner']} {row['world']} {row['start']}->{row['end']} "
                                f"B{row['budget']:g}: {row['mi']:.4f}", refresh=False)

    try:
        rows, paths, meta = run(on_done)
    except KeyboardInterrupt:
        n = counts["computed"]
        print(f"\nrobot-ipp: interrupted; {n} run{'' if n == 1 else 's'} {'was' if n == 1 else 'were'} saved in "
              f"{out}/cells: rerun the same command to continue", file=sys.stderr)
        raise SystemExit(130) from None
    finally:
        if bar is not None:
            bar.close()
    print(f"{len(rows)} runs ({counts['computed']} computed, {counts['read back']} read back) in "
          f"{meta['wall_s'] / 60:.1f} min of sweep time; wrote " + ", ".join(str(p) for p in paths))
    print((out / "table.md").read_text())


def _bench_setup(args, name: str) -> tuple[Path, int]:
    import os

    from robot_ipp.bench.runner import check_workers

    out = Path(args.out or f"recordings/bench_{name}{'_quick' if args.quick else ''}")
    return out, check_workers(args.workers if args.workers is not None else os.cpu_count() or 1)


def cmd_bench_paper(args) -> None:
    from robot_ipp.bench.paper import PLANNERS, PROFILES, WORLDS, plan_cells, run_paper

    profile = PROFILES["quick" if args.quick else "full"]
    out, workers = _bench_setup(args, "paper")
    cells = plan_cells(profile, tuple(args.worlds or WORLDS), args.seeds, tuple(args.planners or PLANNERS))
    _run_bench(args, "bench paper", out, len(cells),
               lambda on_done: run_paper(out, profile, cells, workers, args.backend, args.ray_address, on_done))


def cmd_bench_transfer(args) -> None:
    from robot_ipp.bench.transfer import PROFILES, check_worlds, make_cells, run_transfer

    profile = PROFILES["quick" if args.quick else "full"]
    out, workers = _bench_setup(args, "transfer")
    worlds = check_worlds(profile, tuple(args.worlds) if args.worlds else None)
    total = sum(map(len, make_cells(profile, worlds, args.seed, out)))
    _run_bench(args, "bench transfer", out, total, lambda on_done: run_transfer(
        out, profile, worlds, args.seed, workers, args.backend, args.ray_address, on_done))


def cmd_bench_policy(args) -> None:
    from robot_ipp.bench.policy import PROFILES, check_worlds, make_cells, rl_reference, run_policy_bench

    profile = PROFILES["quick" if args.quick else "full"]
    out, workers = _bench_setup(args, "policy")
    worlds = check_worlds(profile, tuple(args.worlds) if args.worlds else None)
    given = Path(args.reference or f"recordings/bench_paper{'_quick' if args.quick else ''}")
    reference: Path | None = given
    if args.reference is None and not (given / "cells").is_dir():
        reference = None  # no bench paper results yet: zero-shot only
        print("robot-ipp: no bench paper results to compare with (give --reference DIR): zero-shot MI only",
              file=sys.stderr)
    try:
        ref = rl_reference(reference, profile)  # a bad folder fails here, before any bar
    except UserError:
        if args.reference is not None:
            raise
        print(f"robot-ipp: {reference} holds no RL run of the current RL options to compare with: zero-shot MI only",
              file=sys.stderr)
        ref = {}
    total = sum(map(len, make_cells(profile, worlds, args.seed, out)))
    _run_bench(args, "bench policy", out, total, lambda on_done: run_policy_bench(
        out, profile, worlds, args.seed, ref, workers, args.backend, args.ray_address, on_done))


# --------------------------------------------------------------------------------- policy


def _id_list(text: str | None, flag: str) -> tuple[int, ...] | None:
    return None if text is None else tuple(_parse_ids(text, flag, "0,5,26"))


def cmd_policy_train(args) -> None:
    from robot_ipp.files import is_stream
    from robot_ipp.planners.policy import ConfigSpace, train_policy
    from robot_ipp.planners.rl import RLOptions
    from robot_ipp.plots import plot_policy_evals
    from robot_ipp.reward import RewardModel, world_kernel
    from robot_ipp.world import write_json_atomic

    world = _load_world(args.world)
    model = RewardModel(world, world_kernel(world, args.kernel))
    space = ConfigSpace(args.budgets[0], args.budgets[1], _id_list(args.starts, "--starts"), _id_list(args.ends, "--ends"),
                        args.tour_frac)
    out = _writable(args.out, kind="a checkpoint")
    beside = not is_stream(out)  # no evaluation files beside a device (/dev/null.evals.json)
    evals = _writable(out.with_name(out.stem + ".evals.json"), kind="a JSON file") if beside else None
    evals_png = _writable(out.with_name(out.stem + ".evals.png"), kind="a PNG figure") if beside else None
    with _StopFlag(signals=("SIGINT", "SIGTERM")) as stop:
        opts = RLOptions(episodes=args.episodes, device=args.device or "cpu", stop=stop)
        bar, progress = _progress_bar(args.quiet, "ep")
        try:
            res = train_policy(model, space, opts, np.random.default_rng(args.seed), str(out), progress, args.eval_every)
        finally:
            if bar is not None:
                bar.close()
    png = None
    if evals is not None and evals_png is not None:
        write_json_atomic(evals, {"world": world.name, "space": vars(space), "episodes": res.episodes,
                                  "wall_s": res.wall_s, "evals": res.evals})
        png = plot_policy_evals(res.evals, evals_png)
    if res.interrupted:
        print(f"robot-ipp: interrupted after {res.episodes} episodes; the policy so far is in {out} (it plans and "
              "fine-tunes as it is)", file=sys.stderr)
        raise SystemExit(130)
    last = res.evals[-1]
    print(f"policy for {world.name}: {res.episodes} episodes in {res.wall_s:.0f} s; zero-shot mean MI on the "
          f"validation configurations {res.evals[0]['mean_mi']:.4f} (untrained) -> "
          f"{last['mean_mi']:.4f} nats\nwrote {out}" + (f", {evals}, {png}" if beside else ""))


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
    q.add_argument("--ap", default=None, help="with --layer rss: AP index, or 'max' for the strongest AP (the default)")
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
    q.add_argument("--seed", type=_seed, default=0)
    q.add_argument("--name", default=None)
    q.add_argument("--out", required=True, help="world folder to write")
    q.add_argument("--force", action="store_true", help="replace the world already in --out")
    q.set_defaults(func=cmd_world_build)

    from robot_ipp.planners import REGISTRY

    def baseline_opts(q):
        q.add_argument("--generations", type=int, default=None, help="ga: generations (default 50; the paper: 100 on area_two)")
        q.add_argument("--population", type=int, default=None, help="ga: walks per generation (default 100)")
        q.add_argument("--depth", type=int, default=None, help="rg: recursion depth I (default 2)")
        q.add_argument("--split-step", type=float, default=None, help="rg: budget-split grid step [m] (default 1)")

    q = sub.add_parser("plan", help="plan the most informative path <start, end, budget>")
    q.add_argument("--world", required=True)
    q.add_argument("--start", type=int, required=True, help="v_s")
    q.add_argument("--end", type=int, required=True, help="v_t")
    q.add_argument("--budget", type=float, required=True, help="B [m]")
    q.add_argument("--planner", default="rl", help="one of: " + ", ".join(REGISTRY))
    q.add_argument("--episodes", type=int, default=None, help="RL effort N (default 5000): 0.6 N training episodes, then 0.4 N climbing trials "
                   "(--polish-share); with --resume, the training episodes (the climb's trials are the checkpoint's)")
    q.add_argument("--seed", type=_seed, default=0)
    q.add_argument("--out", default=None, help="write the plan JSON here (and its learning curve beside it)")
    q.add_argument("--json", action="store_true")
    q.add_argument("--quiet", action="store_true", help="no progress bar")
    q.add_argument("--device", default=None, help="torch device for RL: cpu (default) or cuda")
    q.add_argument("--checkpoint", default=None, help="RL: write checkpoints here (periodic and final)")
    q.add_argument("--resume", default=None, help="RL: continue the run saved in this checkpoint")
    q.add_argument("--init-from", default=None,
                   help="rl: fine-tune from this checkpoint's network (a run of another budget/start/terminal, or a "
                   "policy, same world); policy: the policy to plan with")
    q.add_argument("--init-replay", action="store_true", default=None,
                   help="RL with --init-from: also start from its replay buffer (the transitions valid here)")
    q.add_argument("--time-limit", type=float, default=None, help="brute: stop after S seconds with the best so far")
    q.add_argument("--polish", type=int, default=None,
                   help="rl: hill-climb the answer for this many trials on top of --episodes, once "
                   "training has ended (instead of the default share of them, see --polish-share); "
                   "policy: hill-climb the zero-shot walk for this many trials")
    q.add_argument("--polish-share", type=float, default=None,
                   help="rl: the climb's trials taken from --episodes: train (1 - S) x N episodes, then S x N trials "
                   "(default 0.4; 0: no climb)")
    q.add_argument("--polish-from", choices=("best", "elites"), default=None,
                   help="rl: share the climb's trials among the best walks of the basins --imitate-elites keeps "
                   "(default), or climb from the best walk alone")
    q.add_argument("--polish-shift", type=float, default=None,
                   help="rl: the share of the climb's trials that cut one part of the walk short and spend what it "
                   "saved on a detour elsewhere (default 0: the GA's mutation alone)")
    q.add_argument("--polish-fresh", action=argparse.BooleanOptionalAction, default=None,
                   help="rl: the climb's detours prefer vertices the rest of the walk does not visit (default; "
                   "--no-polish-fresh: the GA's detour, which avoids only its own)")
    q.add_argument("--polish-distinct", action=argparse.BooleanOptionalAction, default=None,
                   help="rl: each climbing trial scores a walk the climb has not scored before (default; "
                   "--no-polish-distinct: a trial that draws one is spent unscored)")
    q.add_argument("--polish-anneal", type=float, default=None,
                   help="rl: the climb's first annealing temperature T [nats], falling to 0 (a walk d nats worse is "
                   "taken with probability exp(-d / T); default 0.05; 0: strict gains only)")
    q.add_argument("--imitate-elites", type=int, default=None,
                   help="rl: self-imitate the best walks of this many basins (default 3; 1: the best walk only)")
    q.add_argument("--go-explore", type=int, default=None,
                   help="rl: episodes per round that first return to a runner-up basin's partial walk, on walks of "
                   "25 steps or more (default 2; 0: none)")
    baseline_opts(q)
    kernel_opt(q)
    q.set_defaults(func=cmd_plan)

    q = sub.add_parser("curves", help="plot learning curves of plan runs into one PNG")
    q.add_argument("runs", nargs="+", help="run folders (holding *.curve.csv) or curve CSV files")
    q.add_argument("--out", default="curves.png")
    q.set_defaults(func=cmd_curves)

    def mission_opts(q):
        from robot_ipp.sim.follower import FOLLOWERS

        q.add_argument("--robot", choices=("diffbot", "husky"), default="diffbot",
                       help="the shipped 0.4 x 0.3 m differential drive, or pybullet_data's husky")
        q.add_argument("--follower", choices=FOLLOWERS, default="heading",
                       help="turn in place then drive (default), or pure pursuit")
        q.add_argument("--max-speed", type=float, default=0.5, help="[m/s]")
        q.add_argument("--timeout", type=float, default=None, help="mission timeout [simulated s] (default: from the length)")
        q.add_argument("--quiet", action="store_true", help="no progress bar")

    q = sub.add_parser("simulate", help="drive a plan in pybullet, sample WiFi every d metres, log to MCAP")
    q.add_argument("--plan", required=True, help="plan JSON written by `robot-ipp plan --out`")
    q.add_argument("--out", required=True, help="recording to write (NAME.mcap)")
    q.add_argument("--seed", type=_seed, default=0, help="seed of the RSS reading noise")
    mission_opts(q)
    q.set_defaults(func=cmd_simulate)

    q = sub.add_parser("inspect", help="a recording's topics, counts, duration, distance, samples, status")
    q.add_argument("recording")
    q.add_argument("--csv", default=None, help="export the WiFi samples to this CSV")
    q.add_argument("--render", default=None, help="draw the trajectory and samples over the map (PNG)")
    q.add_argument("--json", action="store_true")
    q.set_defaults(func=cmd_inspect)

    q = sub.add_parser("recover", help="salvage a killed run's NAME.mcap.part up to its last complete chunk")
    q.add_argument("broken")
    q.add_argument("-o", "--out", required=True)
    q.set_defaults(func=cmd_recover)

    q = sub.add_parser("validate", help="re-estimate the GP from a recording: MI, entropy and RMSE before/after")
    q.add_argument("recording")
    q.add_argument("--json", action="store_true")
    q.add_argument("--png", default=None, help="figure path (default: beside the recording)")
    q.add_argument("--seed", type=_seed, default=0, help="seed of the kernel fits and the random comparison walk")
    q.set_defaults(func=cmd_validate)

    q = sub.add_parser("run", help="plan -> simulate -> log -> validate in one command")
    q.add_argument("--world", default="area_one")
    q.add_argument("--start", type=int, default=0)
    q.add_argument("--end", type=int, default=0)
    q.add_argument("--budget", type=float, default=40.0)
    q.add_argument("--planner", default="rl", help="one of: " + ", ".join(REGISTRY))
    q.add_argument("--episodes", type=int, default=None, help="RL effort N (default 5000): 0.6 N training episodes, then 0.4 N climbing trials "
                   "(--polish-share)")
    q.add_argument("--seed", type=_seed, default=0)
    q.add_argument("--device", default=None)
    q.add_argument("--init-from", default=None,
                   help="policy: the policy checkpoint to plan with; rl: fine-tune from this checkpoint")
    q.add_argument("--out-dir", default="recordings", help="the run goes into OUT_DIR/NAME/")
    q.add_argument("--name", default=None, help="run folder name (default: from the configuration, and the seed when it is not 0)")
    q.add_argument("--json", action="store_true", help="print the validation report as JSON")
    baseline_opts(q)
    kernel_opt(q)
    mission_opts(q)
    q.set_defaults(func=cmd_run)

    q = sub.add_parser("bench", help="reproduce the paper's experiments")
    bsub = q.add_subparsers(dest="bench_cmd", required=True)
    def sweep_opts(q, name: str, quick: str, worlds: str):
        q.add_argument("--quick", action="store_true", help=quick)
        q.add_argument("--out", default=None, help=f"results folder (default recordings/bench_{name}[_quick]); rerun to resume")
        q.add_argument("--workers", type=int, default=None, help="parallel runs (default: one per core)")
        q.add_argument("--backend", choices=("process", "ray"), default="process")
        q.add_argument("--ray-address", default=None,
                       help="ray: a running cluster's address (default: start a local one for this sweep)")
        q.add_argument("--worlds", nargs="+", default=None, help=f"only these worlds (default {worlds})")
        q.add_argument("--quiet", action="store_true", help="no progress bar")

    q = bsub.add_parser("paper", help="every planner on the paper's 20 configurations: CSV, table, figures")
    sweep_opts(q, "paper", "the quick profile: 2 budgets per area, short runs, 2 seeds", "area_one area_two")
    q.add_argument("--seeds", type=int, default=None, help="seeds for RL and GA (default: 5, quick 2)")
    q.add_argument("--planners", nargs="+", default=None, help="only these planners (default rl ga greedy rg brute)")
    q.set_defaults(func=cmd_bench_paper)

    q = bsub.add_parser("transfer", help="Figs. 10-12: fine-tuning a base network vs random initialisation "
                        "on other budgets, terminals and starts")
    sweep_opts(q, "transfer", "area_one only, one target per experiment, short runs", "the profile's")
    q.add_argument("--seed", type=_seed, default=0)
    q.set_defaults(func=cmd_bench_transfer)

    q = bsub.add_parser("policy", help="one conditioned policy per world on the paper's 20 configurations: zero-shot "
                        "MI vs per-configuration RL, and fine-tuning episodes to match it")
    sweep_opts(q, "policy", "area_one, the quick profile's 4 configurations, short training", "the profile's")
    q.add_argument("--reference", default=None, help="bench paper results folder whose RL runs are the reference "
                   "(default recordings/bench_paper[_quick] when it exists)")
    q.add_argument("--seed", type=_seed, default=0)
    q.set_defaults(func=cmd_bench_policy)

    q = sub.add_parser("policy", help="one Q-network for many configurations <v_s, v_t, B>")
    psub = q.add_subparsers(dest="policy_cmd", required=True)
    q = psub.add_parser("train", help="train a conditioned Q-network on configurations drawn at random; plan with "
                        "`plan --planner policy --init-from OUT` (zero-shot) or fine-tune with `--planner rl --init-from OUT`")
    q.add_argument("--world", required=True)
    q.add_argument("--budgets", nargs=2, type=float, required=True, metavar=("LO", "HI"), help="B drawn uniformly in [LO, HI] m")
    q.add_argument("--starts", default=None, help="v_s drawn from these ids, e.g. 0,5 (default: every vertex)")
    q.add_argument("--ends", default=None, help="v_t of non-tours drawn from these ids (default: every vertex)")
    q.add_argument("--tour-frac", type=float, default=0.5, help="share of tours v_t = v_s (default 0.5)")
    q.add_argument("--episodes", type=int, default=None, help="training episodes (default 20000)")
    q.add_argument("--eval-every", type=int, default=500, help="episodes between zero-shot validations")
    q.add_argument("--seed", type=_seed, default=0)
    q.add_argument("--device", default=None, help="torch device: cpu (default) or cuda")
    q.add_argument("--out", required=True, help="policy checkpoint to write (NAME.pt; NAME.evals.json/png beside it)")
    q.add_argument("--quiet", action="store_true", help="no progress bar")
    kernel_opt(q)
    q.set_defaults(func=cmd_policy_train)

    q = sub.add_parser("reward", help="f_D of a walk: MI, cost, number of samples")
    q.add_argument("--world", required=True)
    q.add_argument("--path", required=True, help="comma-separated vertex ids, e.g. 0,1,3,1,0")
    q.add_argument("--json", action="store_true")
    kernel_opt(q)
    q.set_defaults(func=cmd_reward)
    return p


def main(argv: list[str] | None = None) -> int:
    from robot_ipp.errors import sigterm_as_interrupt

    with sigterm_as_interrupt():  # SIGTERM cleans up and ends as Ctrl-C does
        return _main(argv)


def _main(argv: list[str] | None) -> int:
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
    except RecursionError:  # json's parser on thousands of nested brackets
        print("robot-ipp: error: an input file nests too deeply to read (a JSON file of thousands of levels?); "
              "check the files given", file=sys.stderr)
        return 2
    except OSError as e:  # a full disk, a name too long, a folder gone: what the system said, in one line
        _os_error_line(e)
        return 2
    return 0


def _os_error_line(e: OSError) -> None:
    import os

    try:
        os.getcwd()
        where = f"{e.filename}: " if e.filename else ""
        print(f"robot-ipp: error: {where}{e.strerror or e}", file=sys.stderr)
    except FileNotFoundError:
        print("robot-ipp: error: the current folder no longer exists; cd to one that does", file=sys.stderr)
    try:
        if sys.stdout is not None:  # (None: closed by the shell)
            sys.stdout.flush()
    except OSError:  # stdout itself failed (a full disk): drop what it holds, or Python reports it again at exit
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())


if __name__ == "__main__":
    sys.exit(main())
