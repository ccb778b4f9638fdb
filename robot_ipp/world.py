"""Worlds: a floor plan, a way-point graph in its free space, access points, pilot locations.

A world is a folder holding ``world.json`` and the floor-plan image it names. Shipped worlds live
in the repository's ``worlds/`` folder; any other folder (such as one ``world build`` wrote) is
loaded by its path. Vertex ids are list indices and are part of the contract: the paper's
configurations name them.
"""

from __future__ import annotations

import json
import logging
import math
import os
import shutil
import tempfile
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import networkx as nx
import numpy as np

from robot_ipp.errors import UserError, is_number, shown
from robot_ipp.files import mode_of, write_text
from robot_ipp.floorplan import FREE, FloorPlan, load_floorplan, save_floorplan

log = logging.getLogger(__name__)

WORLD_FILE = "world.json"
#: where shipped worlds live (override with ROBOT_IPP_WORLDS)
WORLDS_DIR = Path(os.environ.get("ROBOT_IPP_WORLDS", Path(__file__).resolve().parent.parent / "worlds"))
KERNEL_NAMES = ("exponential", "matern32", "matern52", "rbf")
MAX_EDGE_SAMPLES = 1000
"""the most that the longest edge / sample_interval may be: the samples one step adds to the GP
(the samples of a whole walk are bounded by ``env.MAX_WALK_SAMPLES``)"""
MAX_VERTICES = 5000
"""the most vertices a world may have: every reward is an MI over all of them (an n x n GP
covariance; 5000: 0.2 GB, and `reward` about 6 s)"""
MAX_ACCESS_POINTS = 256
MAX_PILOT = 2000
"""the most access points and pilot locations a world may have (each AP a shadowing field, the
pilots the kernel's fit)"""
MAX_OFF_PLAN_M = 1000.0
"""how far [m] beyond the floor plan's image an access point or a pilot location may lie (an AP
next door or outdoors); vertices lie on it"""


@dataclass(frozen=True, eq=False)
class World:
    """A way-point graph on a floor plan.

    vertices: (n, 2) positions [m], index = vertex id. edges: (m, 2) vertex ids, u < v.
    lengths: (m,) Euclidean edge lengths [m]. sample_interval: d [m] between samples along a path.
    access_points: (k, 2) [m]. pilot: (p, 2) pilot sample locations [m].
    kernel: the world's kernel presets as written in its file ({"default": ..., "paper": {...}}).
    field: synthetic-field settings ({"seed": int, ...overrides of FieldParams}).
    """

    name: str
    root: Path
    floorplan: FloorPlan
    vertices: np.ndarray
    edges: np.ndarray
    lengths: np.ndarray
    sample_interval: float
    access_points: np.ndarray
    pilot: np.ndarray
    kernel: dict = field(default_factory=dict)
    field: dict = field(default_factory=dict)
    description: str = ""

    @property
    def n_vertices(self) -> int:
        return len(self.vertices)

    @cached_property
    def graph(self) -> nx.Graph:
        """Undirected networkx graph, edge attribute ``weight`` = length [m]."""
        g = nx.Graph()
        g.add_nodes_from(range(self.n_vertices))
        for (u, v), w in zip(self.edges.tolist(), self.lengths.tolist()):
            g.add_edge(u, v, weight=w)
        return g

    @cached_property
    def neighbours(self) -> list[list[int]]:
        """Sorted neighbour ids of each vertex."""
        return [sorted(self.graph.neighbors(v)) for v in range(self.n_vertices)]

    @cached_property
    def edge_length(self) -> dict[tuple[int, int], float]:
        """(u, v) -> length [m], both directions."""
        out = {}
        for (u, v), w in zip(self.edges.tolist(), self.lengths.tolist()):
            out[(u, v)] = out[(v, u)] = w
        return out

    @cached_property
    def adjacency(self) -> np.ndarray:
        """(n, n) edge lengths [m]; 0 where there is no edge."""
        a = np.zeros((self.n_vertices, self.n_vertices))
        a[self.edges[:, 0], self.edges[:, 1]] = self.lengths
        a[self.edges[:, 1], self.edges[:, 0]] = self.lengths
        return a

    @cached_property
    def shortest(self) -> np.ndarray:
        """(n, n) shortest-path lengths [m] over the graph (all pairs, Dijkstra)."""
        d = np.full((self.n_vertices, self.n_vertices), np.inf)
        for s, dist in nx.all_pairs_dijkstra_path_length(self.graph, weight="weight"):
            for t, v in dist.items():
                d[s, t] = v
        return d

    def shortest_path(self, start: int, end: int) -> list[int]:
        """A shortest walk start -> end (vertex ids); [start] when start == end."""
        return [int(v) for v in nx.shortest_path(self.graph, start, end, weight="weight")]

    def check_path(self, path: list[int]) -> float:
        """Validate a walk (ids, consecutive vertices joined by edges); return its cost [m]."""
        if len(path) == 0:
            raise UserError("the path is empty; give at least one vertex id, e.g. --path 0,1,0")
        for v in path:
            if not (0 <= v < self.n_vertices):
                raise UserError(f"vertex {v} is not in world {self.name} (ids 0-{self.n_vertices - 1})")
        cost = 0.0
        for u, v in zip(path[:-1], path[1:]):
            w = self.edge_length.get((u, v))
            if w is None:
                raise UserError(f"step {u} -> {v} is not an edge of world {self.name}; see `robot-ipp world show {self.name}`")
            cost += w
        return cost

    def to_json(self) -> dict:
        """The JSON contract of ``world show`` (without the kernel, which the caller adds)."""
        return {
            "name": self.name,
            "vertices": self.vertices.tolist(),
            "edges": [[int(u), int(v), float(w)] for (u, v), w in zip(self.edges.tolist(), self.lengths.tolist())],
            "sample_interval": self.sample_interval,
            "pilot": self.pilot.tolist(),
            "access_points": self.access_points.tolist(),
        }


def list_worlds() -> list[str]:
    """Names of the shipped worlds."""
    if not WORLDS_DIR.is_dir():
        return []
    return sorted(p.parent.name for p in WORLDS_DIR.glob(f"*/{WORLD_FILE}"))


def resolve_world_dir(name_or_path: str | Path) -> Path:
    """A shipped world's folder by name, or a world folder (or its world.json) by path."""
    p = Path(name_or_path)
    if p.is_file() and p.name == WORLD_FILE:
        return p.parent
    if p.is_dir() and (p / WORLD_FILE).is_file():
        return p
    shipped = WORLDS_DIR / str(name_or_path)
    if "/" not in str(name_or_path) and (shipped / WORLD_FILE).is_file():
        return shipped
    known = ", ".join(list_worlds()) or "none"
    raise UserError(f"unknown world '{name_or_path}'; use a shipped world ({known}) or the path of a folder with {WORLD_FILE}")


def check_not_world_file(path: str | Path) -> None:
    """A one-line UserError when an output ``path`` is a world's own ``world.json`` or the floor
    plan it names: no command writes over them (a world naming an image outside its folder and
    its subfolders is not seen)."""
    found = world_file_role(path)
    if found is not None:
        raise UserError(f"cannot write {path}: it is the {found[0]} of the world in {found[1]}; give another path")


def world_file_role(path: str | Path) -> tuple[str, Path] | None:
    """What ``path`` is to a world: ("world file" or "floor plan", the world's folder), or None.

    Every folder above the path (as given, and with its links resolved) that holds a world.json
    is asked, and each of its two files is compared as named and as resolved, so a floor plan in
    a subfolder, or a world file or floor plan that is a link, is found too."""
    given, resolved = Path(os.path.abspath(path)), Path(os.path.realpath(path))
    targets = {given, resolved}
    folders = list(dict.fromkeys([*given.parents, *resolved.parents]))  # nearest first, the path as given first
    for folder in folders:
        wf = folder / WORLD_FILE
        if not os.path.isfile(wf):  # False, not an error, where the name is too long or unreadable
            continue
        files = [("world file", wf)]
        try:
            files.append(("floor plan", folder / json.loads(wf.read_text())["floorplan"]["image"]))
        except (OSError, ValueError, TypeError, KeyError):
            pass
        for role, f in files:
            if {Path(os.path.abspath(f)), Path(os.path.realpath(f))} & targets:
                return role, folder
    return None


def load_world(name_or_path: str | Path) -> World:
    """Load and validate a world; every problem is a one-line UserError. Its ``root`` is absolute,
    so a plan's ``world_dir`` names the same folder from any working folder."""
    root = Path(os.path.abspath(resolve_world_dir(name_or_path)))
    wf = root / WORLD_FILE
    try:
        spec = json.loads(wf.read_text())
    except (OSError, UnicodeDecodeError) as e:
        raise UserError(f"cannot read world file {wf}: {e}") from None
    except json.JSONDecodeError as e:
        raise UserError(f"world file {wf} is not valid JSON (line {e.lineno}: {e.msg}); fix or rebuild it") from None
    except ValueError as e:  # e.g. an integer of more digits than Python converts
        raise UserError(f"world file {wf} is not valid JSON ({e}); fix or rebuild it") from None
    return world_from_spec(spec, root)


def _array(spec: dict, key: str, wf: Path, cols: int, dtype=np.float64) -> np.ndarray:
    if key not in spec:
        raise UserError(f"world file {wf} has no '{key}'; see worlds/area_one/world.json for the format")
    try:
        a = np.asarray(spec[key], dtype=dtype)
    except (TypeError, ValueError, OverflowError):
        raise UserError(f"world file {wf}: '{key}' must be a list of {cols}-number lists") from None
    if a.size == 0:
        a = a.reshape(0, cols)
    if a.ndim != 2 or a.shape[1] != cols or not np.all(np.isfinite(a)):
        raise UserError(f"world file {wf}: '{key}' must be a list of {cols}-number lists")
    return a


def check_on_plan(pts: np.ndarray, plan: FloorPlan, margin: float, what: str) -> None:
    """One line for the first of ``pts`` (named ``what`` and its index) that lies more than
    ``margin`` [m] beyond the floor plan's image."""
    xmin, xmax, ymin, ymax = plan.extent
    off = np.flatnonzero((pts[:, 0] < xmin - margin) | (pts[:, 0] > xmax + margin)
                         | (pts[:, 1] < ymin - margin) | (pts[:, 1] > ymax + margin))
    if len(off):
        beyond = "off the floor plan" if margin == 0 else f"more than {margin:g} m off the floor plan"
        raise UserError(f"{what} {off[0]} at {pts[off[0]].tolist()} lies {beyond} "
                        f"(x {xmin:g} to {xmax:g} m, y {ymin:g} to {ymax:g} m)")


def check_sample_interval(d: float, longest: float, what: str, edge: str, plan: FloorPlan) -> None:
    """One line when a sample interval ``d`` [m] (named ``what``) puts more than MAX_EDGE_SAMPLES
    samples on an edge of ``longest`` [m] (named ``edge``), or is longer than the diagonal of the
    floor ``plan``: a walk would then be sampled at its start and hardly anywhere else."""
    if longest / d > MAX_EDGE_SAMPLES:
        many = f"{longest / d:.3g}" if math.isfinite(longest / d) else f"more than {MAX_EDGE_SAMPLES}"
        raise UserError(f"{what} {d:g} m is {many} samples along {edge} ({longest:.3g} m); the most is "
                        f"{MAX_EDGE_SAMPLES}, so it must be at least {longest / MAX_EDGE_SAMPLES:.3g} m")
    xmin, xmax, ymin, ymax = plan.extent
    diagonal = float(np.hypot(xmax - xmin, ymax - ymin))
    if not d <= diagonal:
        raise UserError(f"{what} {d:g} m is longer than the floor plan's diagonal ({diagonal:.3g} m): a walk would be "
                        f"sampled at its start and hardly anywhere else; give at most {diagonal:.3g} m")


def _in_file(wf: Path, check, *args) -> None:
    """``check(*args)``, its UserError prefixed with the world file's name."""
    try:
        check(*args)
    except UserError as e:
        raise UserError(f"world file {wf}: {e}") from None


def world_from_spec(spec: dict, root: Path) -> World:
    """Build a World from a parsed world file; ``root`` is the folder the image path is relative to."""
    wf = root / WORLD_FILE
    if not isinstance(spec, dict):
        raise UserError(f"world file {wf} must hold a JSON object")
    fp = spec.get("floorplan")
    if not isinstance(fp, dict) or "image" not in fp or "resolution" not in fp:
        raise UserError(f"world file {wf} needs \"floorplan\": {{\"image\", \"resolution\", \"origin\"}}")
    resolution, origin = fp["resolution"], fp.get("origin", [0.0, 0.0])
    if not (isinstance(origin, list) and len(origin) == 2 and all(is_number(v) for v in origin)):
        raise UserError(f"world file {wf}: floorplan origin must be [x, y], two finite numbers of metres")
    if not (is_number(resolution) and resolution > 0):
        raise UserError(f"world file {wf}: floorplan resolution must be a finite number > 0 of metres per pixel, "
                        f"got {shown(resolution)}")
    if not isinstance(fp["image"], str) or not fp["image"]:
        raise UserError(f"world file {wf}: floorplan image must be the file name of the floor plan, e.g. \"floorplan.png\"")
    for key in ("name", "description"):
        if key in spec and not isinstance(spec[key], str):
            raise UserError(f"world file {wf}: '{key}' must be a string")
    plan = load_floorplan(root / fp["image"], float(resolution), (float(origin[0]), float(origin[1])))

    vertices = _array(spec, "vertices", wf, 2)
    edges = _array(spec, "edges", wf, 2, dtype=np.float64)
    if len(vertices) == 0:
        raise UserError(f"world file {wf} has no vertices")
    _in_file(wf, check_on_plan, vertices, plan, 0.0, "vertex")
    if len(vertices) > MAX_VERTICES:
        raise UserError(f"world file {wf} has {len(vertices)} vertices; the most is {MAX_VERTICES} (rebuild it with a "
                        "larger --spacing)")
    if np.any(edges != np.round(edges)):
        raise UserError(f"world file {wf}: edge ends must be integer vertex ids")
    edges = edges.astype(np.int64)
    n = len(vertices)
    if np.any((edges < 0) | (edges >= n)):
        raise UserError(f"world file {wf}: an edge names a vertex outside 0-{n - 1}")
    if np.any(edges[:, 0] == edges[:, 1]):
        raise UserError(f"world file {wf}: an edge joins a vertex to itself")
    edges = np.sort(edges, axis=1)
    if len(np.unique(edges, axis=0)) != len(edges):
        raise UserError(f"world file {wf}: an edge is listed twice")
    lengths = np.linalg.norm(vertices[edges[:, 0]] - vertices[edges[:, 1]], axis=1)  # on the plan: finite
    if np.any(lengths <= 0):
        raise UserError(f"world file {wf}: two vertices of an edge share a position")

    d = spec.get("sample_interval", 0)
    if not (is_number(d) and d > 0):
        raise UserError(f"world file {wf}: 'sample_interval' must be a positive distance in metres")
    d = float(d)
    if len(lengths):
        _in_file(wf, check_sample_interval, d, float(lengths.max()), "'sample_interval'", "its longest edge", plan)
    aps = _array(spec, "access_points", wf, 2)
    if len(aps) == 0:
        raise UserError(f"world file {wf} has no access points")
    pilot = _array(spec, "pilot", wf, 2)
    _in_file(wf, check_on_plan, aps, plan, MAX_OFF_PLAN_M, "access point")
    _in_file(wf, check_on_plan, pilot, plan, MAX_OFF_PLAN_M, "pilot location")
    for key, pts, most in (("access points", aps, MAX_ACCESS_POINTS), ("pilot locations", pilot, MAX_PILOT)):
        if len(pts) > most:
            raise UserError(f"world file {wf} has {len(pts)} {key}; the most is {most}")
    kernel = spec.get("kernel", {"default": "fitted"})
    if not isinstance(kernel, dict):
        raise UserError(f"world file {wf}: 'kernel' must be an object such as {{\"default\": \"fitted\"}}")
    field_spec = spec.get("field", {})
    if not isinstance(field_spec, dict):
        raise UserError(f"world file {wf}: 'field' must be an object such as {{\"seed\": 1}}")

    world = World(
        name=str(spec.get("name", root.name)),
        root=root,
        floorplan=plan,
        vertices=vertices,
        edges=edges,
        lengths=lengths,
        sample_interval=d,
        access_points=aps,
        pilot=pilot,
        kernel=kernel,
        field=field_spec,
        description=str(spec.get("description", "")),
    )
    if not nx.is_connected(world.graph):
        parts = nx.number_connected_components(world.graph)
        raise UserError(f"world {world.name}: the graph is disconnected ({parts} parts); add edges so every vertex is reachable")
    clear = plan.clearance_at(vertices)
    bad = np.flatnonzero(clear <= 0)
    if len(bad):
        raise UserError(f"world {world.name}: vertex {bad[0]} at {vertices[bad[0]].tolist()} is not in free space on the floor plan")
    for (u, v) in edges.tolist():
        if not plan.segment_clear(vertices[u], vertices[v]):
            raise UserError(f"world {world.name}: edge {u}-{v} crosses a wall on the floor plan; remove it or fix the plan")
    return world


# --------------------------------------------------------------------------------------------
# world build: a user's floor plan -> a world folder


@dataclass(frozen=True)
class BuildParams:
    """Settings of ``world build``.

    spacing: grid pitch of the vertices [m]. clearance: least distance [m] of a vertex or an edge
    from any wall (about the robot's half-diagonal). diagonal: also join 8-neighbours.
    sample_interval: d [m]. n_aps / n_pilot: how many to place when none are given.
    """

    spacing: float = 2.0
    clearance: float = 0.35
    diagonal: bool = False
    sample_interval: float = 0.5
    n_aps: int = 6
    n_pilot: int = 20


MAX_GRID_POINTS = 4e6
"""the most grid points ``build_world`` lays over a floor plan (a 2 km square at 1 m)"""


def build_world(
    floorplan_path: str | Path,
    resolution: float,
    out_dir: str | Path,
    params: BuildParams,
    rng: np.random.Generator,
    origin=(0.0, 0.0),
    access_points: np.ndarray | None = None,
    pilot: np.ndarray | None = None,
    name: str | None = None,
) -> World:
    """Turn a floor-plan image into a world folder (floor plan copy + world.json) and load it back.

    Vertices sit on a ``spacing`` grid wherever the clearance allows; edges join grid neighbours
    with line of sight; only the largest connected part is kept. Access points default to
    farthest-point samples of the free space, pilot locations to random free points (seeded).
    """
    for flag, v in (("--spacing", params.spacing), ("--sample-interval", params.sample_interval)):
        if not (is_number(v) and v > 0):
            raise UserError(f"{flag} must be a finite number > 0 m, got {v}")
    if not (is_number(params.clearance) and params.clearance >= 0):
        raise UserError(f"--clearance must be a finite number >= 0 m, got {params.clearance}")
    for n, given, flag, most in ((params.n_aps, access_points, "--n-aps", MAX_ACCESS_POINTS),
                                 (params.n_pilot, pilot, "--n-pilot", MAX_PILOT)):
        count, flag = (n, flag) if given is None else (len(given), {"--n-aps": "--aps", "--n-pilot": "--pilot"}[flag])
        if count > most:
            raise UserError(f"{flag}: {count} {'points' if given is not None else 'asked for'}; the most is {most}")
    plan = load_floorplan(floorplan_path, resolution, origin)
    longest = params.spacing * (np.sqrt(2.0) if params.diagonal else 1.0)
    check_sample_interval(params.sample_interval, longest, "--sample-interval",
                          "a diagonal edge of the --spacing grid" if params.diagonal else "an edge of the --spacing grid",
                          plan)
    for given, flag in ((access_points, "--aps"), (pilot, "--pilot")):
        if given is not None:
            check_on_plan(np.asarray(given, dtype=np.float64), plan, MAX_OFF_PLAN_M, f"{flag} point")
    xmin, xmax, ymin, ymax = plan.extent
    cells = ((xmax - xmin) / params.spacing) * ((ymax - ymin) / params.spacing)
    if not cells <= MAX_GRID_POINTS:
        raise UserError(f"a {params.spacing:g} m grid over {xmax - xmin:g} x {ymax - ymin:g} m is {cells:.3g} points "
                        f"(at most {MAX_GRID_POINTS:g}); raise --spacing or check --scale")
    xs = np.arange(xmin + params.spacing / 2, xmax, params.spacing)
    ys = np.arange(ymin + params.spacing / 2, ymax, params.spacing)
    gx, gy = np.meshgrid(xs, ys)  # rows: y ascending, columns: x ascending
    grid = np.stack([gx.ravel(), gy.ravel()], axis=1)
    ok = plan.clearance_at(grid) > params.clearance
    index = -np.ones(len(grid), dtype=np.int64)
    index[ok] = np.arange(ok.sum())
    verts = grid[ok]
    if len(verts) < 2:
        raise UserError(f"floor plan {floorplan_path}: fewer than 2 grid points have {params.clearance} m clearance; lower --spacing or --clearance, or check the scale")
    ny, nx_ = gy.shape
    steps = [(0, 1), (1, 0)] + ([(1, 1), (1, -1)] if params.diagonal else [])
    edges = []
    for r in range(ny):
        for c in range(nx_):
            a = index[r * nx_ + c]
            if a < 0:
                continue
            for dr, dc in steps:
                rr, cc = r + dr, c + dc
                if 0 <= rr < ny and 0 <= cc < nx_ and index[rr * nx_ + cc] >= 0:
                    b = index[rr * nx_ + cc]
                    if plan.segment_clear(verts[a], verts[b], params.clearance):
                        edges.append((int(a), int(b)))
    g = nx.Graph()
    g.add_nodes_from(range(len(verts)))
    g.add_edges_from(edges)
    keep = sorted(max(nx.connected_components(g), key=len))
    if len(keep) < 2:
        raise UserError(f"floor plan {floorplan_path}: no two grid points are joined by line of sight; lower --spacing")
    if len(keep) > MAX_VERTICES:
        raise UserError(f"a {params.spacing:g} m grid on {Path(floorplan_path).name} gives {len(keep)} connected vertices; "
                        f"the most is {MAX_VERTICES}: raise --spacing (to about "
                        f"{params.spacing * np.sqrt(len(keep) / MAX_VERTICES) * 1.05:.2g} m) or check --scale")
    if len(keep) < len(verts):
        log.info("world build: kept the largest connected part, %d of %d vertices", len(keep), len(verts))
    remap = {old: new for new, old in enumerate(keep)}
    verts = verts[keep]
    edges = [(remap[a], remap[b]) for a, b in edges if a in remap and b in remap]

    free_pts = _free_points(plan, params.clearance, rng, 4000)
    for n, given, flag in ((params.n_aps, access_points, "--n-aps"), (params.n_pilot, pilot, "--n-pilot")):
        if given is None and n > len(free_pts):
            raise UserError(f"{flag} {n}: the floor plan has only {len(free_pts)} free pixels with {params.clearance:g} m "
                            "clearance to place them on; ask for fewer")
    if access_points is None:
        access_points = _farthest_points(free_pts, params.n_aps, rng)
    if pilot is None:
        pilot = free_pts[rng.choice(len(free_pts), size=params.n_pilot, replace=False)]
    out = Path(os.path.realpath(out_dir))  # a link is built through: staged beside the folder it names
    spec = {
        "name": name or Path(out_dir).name,  # (the name given, not a link's target)
        "description": f"built from {Path(floorplan_path).name} by robot-ipp world build",
        "floorplan": {"image": "floorplan.png", "resolution": resolution, "origin": list(origin)},
        "vertices": np.round(verts, 4).tolist(),
        "edges": [list(e) for e in edges],
        "sample_interval": params.sample_interval,
        "access_points": np.round(np.asarray(access_points, dtype=float), 4).tolist(),
        "pilot": np.round(np.asarray(pilot, dtype=float), 4).tolist(),
        "kernel": {"default": "fitted"},
        "field": {"seed": int(rng.integers(2**31))},
    }
    # built and checked beside the target first: a build that fails leaves a world already at
    # ``out`` as it was, and no half-built folder
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.building-"))
    try:
        save_floorplan(staging / "floorplan.png", plan.labels)
        write_world_file(staging, spec)
        load_world(staging)
        out.mkdir(exist_ok=True)
        for name_ in ("floorplan.png", WORLD_FILE):
            mode = mode_of(out / name_)  # a world rebuilt (--force) keeps its files' modes
            if mode is not None:
                os.chmod(staging / name_, mode)
            os.replace(staging / name_, out / name_)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return load_world(out)


def write_json_atomic(path: Path, obj: dict) -> None:
    """Write a JSON file atomically (``files.replacing``: a crash never leaves half a file, and its
    folder is made)."""
    write_text(path, json.dumps(obj, indent=1) + "\n")


def write_world_file(folder: Path, spec: dict) -> None:
    """Write world.json atomically."""
    write_json_atomic(folder / WORLD_FILE, spec)


def _free_points(plan: FloorPlan, clearance: float, rng: np.random.Generator, n: int) -> np.ndarray:
    """Up to n random points [m] with more than ``clearance`` from every wall."""
    rows, cols = np.nonzero((plan.clearance() > clearance) & (plan.labels == FREE))
    if len(rows) == 0:
        raise UserError("the floor plan has no free space with the requested clearance")
    pick = rng.choice(len(rows), size=min(n, len(rows)), replace=False)
    h = plan.labels.shape[0]
    x = plan.origin[0] + (cols[pick] + 0.5) * plan.resolution
    y = plan.origin[1] + (h - rows[pick] - 0.5) * plan.resolution
    return np.stack([x, y], axis=1)


def _farthest_points(points: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    """Greedy farthest-point sampling of k points from ``points``."""
    chosen = [int(rng.integers(len(points)))]
    dist = np.linalg.norm(points - points[chosen[0]], axis=1)
    for _ in range(1, min(k, len(points))):
        nxt = int(np.argmax(dist))
        chosen.append(nxt)
        dist = np.minimum(dist, np.linalg.norm(points - points[nxt], axis=1))
    return points[chosen]
