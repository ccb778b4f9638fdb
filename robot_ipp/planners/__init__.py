"""Planners: one algorithm per file, one signature, one registry.

Every planner is ``fn(problem, rng, options, progress) -> PlanResult``. ``options`` is the
planner's own frozen dataclass (its fields are the knobs the CLI exposes); ``progress`` is an
optional callback ``progress(done, total, stats)`` for a progress bar. Modules load on first use,
so asking for the brute force never imports torch.
"""

from __future__ import annotations

import hashlib
import importlib
import json
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from typing import Any, NamedTuple

import numpy as np

from robot_ipp.env import BUDGET_EPS, check_problem
from robot_ipp.errors import UserError, is_int, is_number
from robot_ipp.reward import RewardModel
from robot_ipp.world import World, load_world

Progress = Callable[[int, int, dict], None]


def plan_world(plan: dict) -> World:
    """The world a plan (the JSON of ``robot-ipp plan``) was made for: its ``world_dir`` while that
    still holds it, else the shipped world of its name."""
    world = None
    if plan.get("world_dir"):
        try:
            world = load_world(plan["world_dir"])
        except UserError:
            world = None
    world = world or load_world(plan["world"])
    if world.name != plan["world"]:
        raise UserError(f"the plan is for world '{plan['world']}', but its folder holds world '{world.name}'")
    return world


PLAN_KEYS = ("planner", "world", "start", "end", "budget", "path", "mi")
"""the keys every plan JSON (``robot-ipp plan --out``) holds"""


def check_plan(plan, where: str) -> tuple[World, list[int]]:
    """A plan's world and path, after checking what a reader of the plan relies on: its keys and
    their types, a path that is a walk of that world from start to end, within the budget. One
    UserError line naming ``where`` (the plan file, or the recording it is attached to) if not."""
    if not isinstance(plan, dict) or any(k not in plan for k in PLAN_KEYS):
        raise UserError(f"{where} is not a robot-ipp plan: it needs the keys {', '.join(PLAN_KEYS)}")

    bad = [k for k, ok in (("planner", isinstance(plan["planner"], str)), ("world", isinstance(plan["world"], str)),
                           ("world_dir", isinstance(plan.get("world_dir", ""), (str, type(None)))),
                           ("start", is_int(plan["start"])), ("end", is_int(plan["end"])),
                           ("budget", is_number(plan["budget"])), ("mi", is_number(plan["mi"])),
                           ("path", isinstance(plan["path"], list) and len(plan["path"]) > 0
                            and all(is_int(v) for v in plan["path"])),
                           ("kernel", isinstance(plan.get("kernel", {}), (dict, type(None))))) if not ok]
    if bad:
        raise UserError(f"{where}: the plan's {', '.join(bad)} {'is' if len(bad) == 1 else 'are'} not of the right type "
                        "(world and planner: text; start, end, path: vertex ids; budget, mi: finite numbers)")
    world = plan_world(plan)
    path = list(plan["path"])
    try:
        cost = world.check_path(path)
    except UserError as e:
        raise UserError(f"{where}: its path is not a walk of world {world.name} ({e}); is it a plan for another world?") from None
    if path[0] != plan["start"] or path[-1] != plan["end"]:
        raise UserError(f"{where}: the path does not run from start {plan['start']} to end {plan['end']}")
    if cost > plan["budget"] + BUDGET_EPS:
        raise UserError(f"{where}: the path is {cost:g} m long, over the plan's budget of {plan['budget']:g} m")
    return world, path


@dataclass(frozen=True)
class Problem:
    """An IPP instance <G, v_s, v_t, f_D, B>: the reward model (world + kernel), ids and budget [m]."""

    model: RewardModel
    start: int
    end: int
    budget: float

    def __post_init__(self):
        check_problem(self.model.world, self.start, self.end, self.budget)

    @property
    def world(self) -> World:
        return self.model.world


class PlanResult(NamedTuple):
    """A planner's answer: the walk, f_D [nats], cost [m], wall time [s], training episodes (RL),
    planner extras, and its effort: the walks or evaluations it scored, in the planner's own unit
    (``bench.paper.EFFORT_UNIT``), the quantity the paper's comparison holds equal."""

    path: list[int]
    mi: float
    cost: float
    wall_s: float
    episodes: int | None = None
    extra: dict = {}
    effort: int | None = None


@dataclass(frozen=True)
class PlannerSpec:
    name: str
    module: str
    function: str
    options: str
    help: str
    defaults: dict = field(default_factory=dict)
    #: trains in episodes: its progress is counted in episodes, and it writes a learning curve
    #: beside its plan and keeps checkpoints
    trains: bool = False

    def load(self) -> tuple[Callable[..., PlanResult], type]:
        mod = importlib.import_module(self.module)
        return getattr(mod, self.function), getattr(mod, self.options)


REGISTRY: dict[str, PlannerSpec] = {
    spec.name: spec
    for spec in (
        PlannerSpec("rl", "robot_ipp.planners.rl", "plan_rl", "RLOptions",
                    "Q-learning with an LSTM Q-network, constrained exploration (the paper's planner)",
                    trains=True),
        PlannerSpec("rl-naive", "robot_ipp.planners.rl", "plan_rl", "RLOptions",
                    "the same with naive exploration (any neighbour, budget or not): the ablation",
                    {"exploration": "naive"}, trains=True),
        PlannerSpec("brute", "robot_ipp.planners.brute_force", "plan_brute", "BruteOptions",
                    "exhaustive depth-first search over walks (the optimum, when it completes)"),
        PlannerSpec("rg", "robot_ipp.planners.recursive_greedy", "plan_rg", "RGOptions",
                    "recursive greedy (Chekuri & Pal), depth I = 2, second halves conditioned on the first"),
        PlannerSpec("greedy", "robot_ipp.planners.greedy", "plan_greedy", "GreedyOptions",
                    "add the vertex of best marginal MI per metre of Steiner-TSP route (Wei et al.)"),
        PlannerSpec("ga", "robot_ipp.planners.genetic", "plan_ga", "GAOptions",
                    "genetic algorithm over valid walks: tournament, crossover at common vertices, detours"),
        PlannerSpec("policy", "robot_ipp.planners.policy", "plan_zero_shot", "ZeroShotOptions",
                    "zero-shot: one greedy rollout of a policy trained across configurations (--init-from POLICY)"),
    )
}


def get_planner(name: str) -> PlannerSpec:
    if name not in REGISTRY:
        raise UserError(f"unknown planner '{name}'; choose one of {', '.join(REGISTRY)}")
    return REGISTRY[name]


def make_options(name: str, **given: Any):
    """The planner's options dataclass from keyword values (None = default; unknown keys ignored)."""
    spec = get_planner(name)
    _, opts_cls = spec.load()
    names = {f.name for f in fields(opts_cls)}
    kw = {k: v for k, v in {**spec.defaults, **given}.items() if k in names and v is not None}
    return opts_cls(**kw)


def check_options_apply(name: str, given: dict[str, Any]) -> None:
    """A one-line UserError naming the options set in ``given`` (not None; keys as the CLI's flags
    without their dashes) that the planner ``name`` has not, each with the planners that have it,
    rather than ignoring them."""
    def has(planner: str) -> set[str]:
        return {f.name for f in fields(get_planner(planner).load()[1])}

    own = has(name)  # (an unknown planner is one line here)
    foreign = [k for k, v in given.items() if v is not None and k not in own]
    if foreign:
        named = [f"--{k.replace('_', '-')} ({', '.join(p for p in REGISTRY if k in has(p)) or 'no planner'})"
                 for k in foreign]
        one = len(foreign) == 1
        raise UserError(f"{', '.join(named)} {'is not an option' if one else 'are not options'} of the {name} planner; "
                        f"drop {'it' if one else 'them'}")


def stops_when_asked(name: str) -> bool:
    """Whether the planner ``name`` asks its ``stop`` option (a Ctrl-C) whether to stop at its
    next safe point and return what it has; the others are stopped at once."""
    return "stop" in {f.name for f in fields(get_planner(name).load()[1])}


#: the planner options that `robot-ipp plan` (and `run`, some of them) has as flags: each is the
#: flag's name without its dashes
PLAN_OPTIONS = ("episodes", "device", "checkpoint", "resume", "init_from", "init_replay", "time_limit", "generations",
                "population", "depth", "split_step", "polish", "polish_share", "polish_from", "polish_shift",
                "polish_fresh", "polish_distinct", "polish_anneal", "imitate_elites", "go_explore")


def option_name(name: str) -> str:
    """An option as its error lines name it: with its flag, where `plan` has one
    (``polish_share (--polish-share)``), so that both the CLI's users and those who set it by name
    (``rl_variants --set``, the library) recognise it."""
    return f"{name} (--{name.replace('_', '-')})" if name in PLAN_OPTIONS else name


#: options that name files or callbacks of one run, not how it plans: left out of fingerprints
RUN_ONLY_OPTIONS = frozenset({"stop", "checkpoint", "checkpoint_every", "resume", "init_from"})


def climb_on_top(options: dict) -> dict:
    """RL's ``polish`` given without ``polish_share`` (absent or None: not given) climbs on top of the
    episodes rather than within the default share of them: ``options`` with ``polish_share`` 0 then,
    else as they are. The one place of the rule ``--polish N`` and ``rl_variants --set polish=N`` share."""
    if options.get("polish") is not None and options.get("polish_share") is None:
        return {**options, "polish_share": 0.0}
    return options


def beyond_defaults(name: str, options: dict) -> dict:
    """``options`` of the planner ``name`` without those given at their default: what a cell names,
    so options set to the defaults name the defaults' own cell (keys that are no option stay), and
    without those that cannot change the run (``inert``, see ``options_fingerprint``)."""
    now, given = make_options(name), make_options(name, **options)
    inert = given.inert() if hasattr(given, "inert") else frozenset()
    return {k: v for k, v in options.items() if k not in inert and not (hasattr(now, k) and v == getattr(now, k))}


def options_fingerprint(name: str, **given: Any) -> str:
    """A short digest of every option the planner ``name`` will run with (its defaults included),
    so that a benchmark can tell a saved result from one its current defaults would give.

    An options class may name ``NEUTRAL`` values (a dict, field -> value): options added after
    results were recorded, with the value that plans exactly as before they existed. An option
    holding its neutral value is left out, so adding one does not make earlier results stale;
    changing its default does. It may also name, by an ``inert()`` method, the options that cannot
    change a given run (a climb's settings in a run that does not climb): those are left out too."""
    opts = make_options(name, **given)
    neutral = getattr(type(opts), "NEUTRAL", {})
    inert = opts.inert() if hasattr(opts, "inert") else frozenset()
    values = {k: getattr(opts, k) for k in sorted(f.name for f in fields(opts))
              if k not in RUN_ONLY_OPTIONS and k not in inert and not (k in neutral and getattr(opts, k) == neutral[k])}
    text = json.dumps({"planner": get_planner(name).function, "options": values}, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def run_planner(name: str, problem: Problem, rng: np.random.Generator, options=None,
                progress: Progress | None = None) -> PlanResult:
    """Run a registered planner and check its answer: S -> T along edges within B."""
    spec = get_planner(name)
    fn, _ = spec.load()
    res = fn(problem, rng, options if options is not None else make_options(name), progress)
    check_answer(problem, res.path)
    return res


def check_answer(problem: Problem, path: list[int]) -> float:
    """Assert a planner's walk is a valid answer (S -> T along edges within B, meeting T only at its
    end: the walk space of ``planners.walks``); returns its cost [m]."""
    world = problem.world
    if not path or path[0] != problem.start or path[-1] != problem.end:
        raise AssertionError(f"planner returned {path}, which does not run {problem.start} -> {problem.end}")
    if problem.end in path[1:-1]:
        raise AssertionError(f"planner returned {path}, which passes v_t = {problem.end} before its end")
    cost = world.check_path(path)
    if cost > problem.budget + BUDGET_EPS:
        raise AssertionError(f"planner returned a walk of {cost} m over the budget {problem.budget} m")
    return cost
