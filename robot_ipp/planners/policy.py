"""One policy for many configurations: a conditioned Q-network trained across <v_s, v_t, B>.

What the paper leaves as future work (Section VI). ``train_policy`` runs the RL planner's loop
(``rl.learn``: the same exploration, replay, double DQN and schedules) on a ``CondQNet`` whose
input carries v_t and the budget, with every episode's configuration drawn at random from a
``ConfigSpace``. The saved policy then

- plans an unseen configuration zero-shot (``plan_zero_shot``, the registry's ``policy``): one
  greedy rollout restricted to A', so the walk is valid and within budget by construction;
- fine-tunes to one configuration: ``robot-ipp plan --planner rl --init-from POLICY`` (the RL
  planner adopts the conditioned network and starts from the zero-shot walk).

A fixed validation set of configurations, drawn once from the run's generator, is planned
zero-shot every ``eval_every`` episodes: the policy's learning curve.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace

import numpy as np

from robot_ipp.env import BUDGET_EPS, IPPEnv, check_walk_samples, max_walk_len
from robot_ipp.errors import UserError
from robot_ipp.planners import PlanResult, Problem, Progress, rl
from robot_ipp.planners.local_search import hill_climb
from robot_ipp.reward import RewardModel

DEFAULT_POLICY_EPISODES = 20_000


@dataclass(frozen=True)
class ConfigSpace:
    """The configurations a policy trains on: v_s from ``starts``, v_t = v_s with probability
    ``tour_frac`` and otherwise from ``ends`` (other than v_s), B uniform on [budget_lo, budget_hi]
    [m]; draws whose v_t is out of reach within B are drawn again. None: every vertex."""

    budget_lo: float
    """smallest B [m]."""
    budget_hi: float
    """largest B [m]; also the conditioned network's budget scale."""
    starts: tuple[int, ...] | None = None
    """v_s drawn from these ids (None: every vertex)."""
    ends: tuple[int, ...] | None = None
    """v_t of non-tours drawn from these ids (None: every vertex)."""
    tour_frac: float = 0.5
    """probability of a tour, v_t = v_s."""

    def check(self, world) -> None:
        """One-line UserError for a space that holds no valid configuration of ``world``."""
        n = world.n_vertices
        if not (0 < self.budget_lo <= self.budget_hi and np.isfinite(self.budget_hi)):
            raise UserError(f"budgets must be 0 < LO <= HI metres, got {self.budget_lo:g} {self.budget_hi:g}")
        check_walk_samples(world, self.budget_hi, "--budgets HI")
        if not 0.0 <= self.tour_frac <= 1.0:
            raise UserError(f"--tour-frac must be in [0, 1], got {self.tour_frac:g}")
        for name, ids in (("starts", self.starts), ("ends", self.ends)):
            bad = [v for v in ids or () if not 0 <= v < n]
            if bad or (ids is not None and not ids):
                raise UserError(f"--{name} must be vertex ids of {world.name} (0-{n - 1}), got {list(ids or ())}")
        starts, ends = self._pool(self.starts, n), self._pool(self.ends, n)
        reach = world.shortest[np.ix_(starts, ends)]
        if self.tour_frac < 1.0 and not (reach[reach > 0] <= self.budget_hi + BUDGET_EPS).any():
            raise UserError(f"no v_t of --ends is within {self.budget_hi:g} m of a start; raise the budgets")

    @staticmethod
    def _pool(ids: tuple[int, ...] | None, n: int) -> list[int]:
        return list(ids) if ids is not None else list(range(n))

    def draw(self, world, rng: np.random.Generator) -> tuple[int, int, float]:
        starts, ends = self._pool(self.starts, world.n_vertices), self._pool(self.ends, world.n_vertices)
        while True:
            s = int(starts[rng.integers(len(starts))])
            others = [e for e in ends if e != s]
            e = s if (rng.random() < self.tour_frac or not others) else int(others[rng.integers(len(others))])
            b = float(rng.uniform(self.budget_lo, self.budget_hi))
            if world.shortest[s, e] <= b + BUDGET_EPS:
                return s, e, b

    def contains(self, problem: Problem) -> bool:
        n = problem.world.n_vertices
        return (problem.start in self._pool(self.starts, n)
                and (problem.end == problem.start or problem.end in self._pool(self.ends, n))
                and self.budget_lo - BUDGET_EPS <= problem.budget <= self.budget_hi + BUDGET_EPS)


@dataclass
class PolicyResult:
    """What ``train_policy`` did: episodes run, wall time [s], validation curve, stopped early?"""

    episodes: int
    wall_s: float
    evals: list[dict]
    """zero-shot validation: {"episodes", "mean_mi", "wall_s"} at the start and every ``eval_every`` episodes."""
    interrupted: bool


class EnvPool:
    """Environments by start vertex (an environment's reward evaluator is rooted at v_s), re-targeted
    to each episode's v_t and B by ``reset``."""

    def __init__(self, model: RewardModel):
        self.model = model
        self.free: dict[int, list[IPPEnv]] = {}

    def take(self, configs: list[tuple[int, int, float]]) -> list[IPPEnv]:
        used: dict[int, int] = {}
        out = []
        for s, e, b in configs:
            envs = self.free.setdefault(s, [])
            i = used.get(s, 0)
            if i == len(envs):
                envs.append(IPPEnv(self.model, s, e, b))
            used[s] = i + 1
            envs[i].reset(options={"end": e, "budget": b})
            out.append(envs[i])
        return out


def zero_shot(qnet, envs: list[IPPEnv], device) -> list[tuple[float, list[int]]]:
    """The policy's walk for each environment's configuration: (f_D, walk)."""
    out = []
    for env in envs:
        _, f, path = rl.greedy_rollout(env, qnet, None, device, constrained=True)
        out.append((f, path))
    return out


def train_policy(model: RewardModel, space: ConfigSpace, opts: rl.RLOptions, rng: np.random.Generator, out: str,
                 progress: Progress | None = None, eval_every: int = 500, n_eval: int = 20) -> PolicyResult:
    """Train a conditioned Q-network on configurations drawn from ``space``; checkpoint to ``out``
    (periodic and final, atomic). ``opts`` are the RL planner's knobs (episodes default 20000); the
    search options of one configuration's run (self-imitation of basins, Go-Explore, the climb)
    take their v1 values (``RLOptions.V1``): a policy's training uses none of them."""
    world = model.world
    space.check(world)
    opts = replace(opts, **rl.RLOptions.V1, episodes=DEFAULT_POLICY_EPISODES if opts.episodes is None else opts.episodes, conditioned=True,
                   eps_start=rl.EPS_START if opts.eps_start is None else opts.eps_start,
                   budget_scale=float(space.budget_hi), checkpoint=out)
    if opts.init_from or opts.resume:
        raise UserError("a policy trains from a random network; --init-from and --resume are for `robot-ipp plan`")
    rl.check_options(opts)
    rl.check_count("--eval-every", eval_every, 1, " (episodes between zero-shot validations)")
    device = rl.resolve_device(opts.device)
    t0 = time.perf_counter()
    validation = [space.draw(world, rng) for _ in range(n_eval)]
    anchor = Problem(model, *validation[0])
    st = rl.new_state(anchor, opts, rng, device, max_walk_len(world, space.budget_hi))
    mask_np = rl.neighbour_mask(anchor, opts)
    pool, probes = EnvPool(model), EnvPool(model)
    evals: list[dict] = []
    space_json = asdict(space)

    def evaluate() -> None:
        walks = zero_shot(st.qnet, probes.take(validation), device)
        evals.append({"episodes": st.episodes, "mean_mi": float(np.mean([f for f, _ in walks])),
                      "wall_s": time.perf_counter() - t0})

    def draw(k: int) -> list[IPPEnv]:
        return pool.take([space.draw(world, rng) for _ in range(k)])

    def after_round(before: int, k: int) -> None:
        if st.episodes // eval_every > before // eval_every or st.episodes == opts.episodes:
            evaluate()

    def save() -> None:
        rl.save_checkpoint(out, st, anchor, opts, rng, time.perf_counter() - t0,
                           policy={"space": space_json, "evals": evals, "validation": validation})

    def report(done: int, total: int, stats: dict) -> None:
        if progress is not None:  # always (it is passed on only then); for the type checker
            progress(done, total, {"zero_shot_mi": evals[-1]["mean_mi"], "eps": stats["eps"]})

    evaluate()
    interrupted = rl.learn(st, opts, rng, device, draw, after_round, save, report if progress else None, mask_np,
                           keep_best=False)
    save()
    return PolicyResult(st.episodes, time.perf_counter() - t0, evals, interrupted)


# ------------------------------------------------------------------------ zero-shot planner


@dataclass(frozen=True)
class ZeroShotOptions:
    init_from: str | None = None
    """the policy checkpoint written by ``robot-ipp policy train``."""
    device: str = "cpu"
    """torch device: cpu or cuda."""
    polish: int = 0
    """hill-climb the rollout's walk for this many trials (``local_search.hill_climb``, the RL
    planner's climb); 0: the rollout's walk as it is."""
    stop: Callable[[], bool] | None = None
    """asked between climbing trials; True (Ctrl-C) stops the climb and marks the run interrupted
    (the result then holds the walk climbed so far, where the RL planner keeps its trained walk;
    the CLI writes neither)."""


def load_policy(path: str | None, problem: Problem, device):
    """The conditioned Q-network of a policy checkpoint, for ``problem``'s world; and the blob."""
    if not path:
        raise UserError("the policy planner needs --init-from POLICY (train one with `robot-ipp policy train`)")
    blob = rl.load_checkpoint(path)
    if blob.get("policy") is None:
        raise UserError(f"checkpoint {path} is a run of one configuration, not a policy; train one with "
                        "`robot-ipp policy train`, or fine-tune from it with --planner rl --init-from")
    rl.check_compatible(blob, problem, path)
    opts = replace(rl.RLOptions(), **rl.checkpoint_network(blob))
    qnet = rl.make_qnet(problem, opts).to(device)
    qnet.load_state_dict(blob["qnet"])
    return qnet, blob


def plan_zero_shot(problem: Problem, rng: np.random.Generator, opts: ZeroShotOptions,
                   progress: Progress | None = None) -> PlanResult:
    """One greedy rollout of a trained policy on <v_s, v_t, B>, within A' at every step: no training.
    With ``polish``, a hill climb from the rollout's walk follows, drawing from ``rng`` (the rollout
    draws nothing)."""
    rl.check_count("polish", opts.polish, 0, " (local-search trials)")
    device = rl.resolve_device(opts.device)
    t0 = time.perf_counter()
    qnet, blob = load_policy(opts.init_from, problem, device)
    env = IPPEnv(problem.model, problem.start, problem.end, problem.budget)
    (f, path), = zero_shot(qnet, [env], device)
    space = ConfigSpace(**blob["policy"]["space"])
    extra = {"policy": str(opts.init_from), "in_training_space": space.contains(problem)}
    trials = 0
    if opts.polish:
        stopped = False

        def ask(trial: int, best: float) -> bool:  # before each trial: the bar, and Ctrl-C
            nonlocal stopped, trials
            if progress is not None and trial % rl.CLIMB_REPORT_EVERY == 0:
                progress(trial, opts.polish, {"best_mi": best})
            stopped = opts.stop is not None and bool(opts.stop())
            trials += not stopped
            return stopped

        t_climb = time.perf_counter()
        climb = hill_climb(problem, path, rng, opts.polish, ask)
        extra.update(climb_s=time.perf_counter() - t_climb, interrupted=stopped,
                     polish={"trials": trials, "mi_before": f, "steps": climb.steps})
        path, f = climb.path, climb.mi
        if progress is not None and not stopped:
            progress(opts.polish, opts.polish, {"best_mi": f})
    return PlanResult(path, f, problem.world.check_path(path), time.perf_counter() - t0, 0, extra,
                      1 + trials)  # one rollout, then the climbing trials

