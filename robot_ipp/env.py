"""The path MDP of the paper as a Gymnasium environment (Algorithm 1).

State: the partial path P = [v_s, ..., v_k]. Action: a vertex id. An action a is *valid* when it is
a neighbour of v_k and B_r >= Length(v_k, a) + ShortestPath(a, v_t), B_r being the budget left;
then r = f(P + [a]) - f(P) and the episode ends when a = v_t. Any other action ends the episode
with r = -R_c, the reward collected so far, so an invalid episode's rewards add up to zero and a
valid one's to f(P) - f([v_s]).

``info["action_mask"]`` marks the neighbours of v_k (what the Q-network's mask Q_m allows);
``info["valid_mask"]`` marks A', the valid actions (what constrained exploration samples from).
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from robot_ipp.errors import UserError
from robot_ipp.reward import RewardModel

#: slack on budget comparisons [m]: path costs are sums of float edge lengths
BUDGET_EPS = 1e-9
MAX_WALK_SAMPLES = 10_000
"""the most samples a walk within the budget may take (B / d + 1): the GP's state of a walk is a
square matrix of them (10000: 0.8 GB); the paper's largest configuration takes 141"""


def check_walk_samples(world, length: float, what: str) -> None:
    """One line when a walk of ``length`` [m] (named ``what``) takes more than MAX_WALK_SAMPLES samples."""
    n = length / world.sample_interval + 1
    if n > MAX_WALK_SAMPLES:
        most = (MAX_WALK_SAMPLES - 1) * world.sample_interval
        many = f"up to {n:.3g}" if math.isfinite(n) else f"more than {MAX_WALK_SAMPLES}"
        raise UserError(f"{what} {length:g} m is {many} samples at d = {world.sample_interval:g} m; the most is "
                        f"{MAX_WALK_SAMPLES}, so it can be at most {most:g} m on world {world.name}")


def check_problem(world, start: int, end: int, budget: float) -> None:
    """One-line UserError when no valid path exists for <v_s, v_t, B> on ``world``."""
    for name, v in (("start", start), ("end", end)):
        if not (0 <= v < world.n_vertices):
            raise UserError(f"{name} vertex {v} is not in world {world.name} (ids 0-{world.n_vertices - 1})")
    if not (budget >= 0 and np.isfinite(budget)):
        raise UserError(f"budget must be a non-negative distance in metres, got {budget}")
    check_walk_samples(world, budget, "a budget of")
    sp = world.shortest[start, end]
    if sp > budget + BUDGET_EPS:
        raise UserError(f"no path from {start} to {end} within {budget:g} m: the shortest is {sp:g} m; raise --budget")


def max_walk_len(world, budget: float) -> int:
    """The most vertices a walk within ``budget`` [m] can have: every step spends at least the
    shortest edge."""
    return int(np.floor(budget / float(world.lengths.min()) + BUDGET_EPS)) + 1


class IPPEnv(gym.Env):
    """Informative path planning on a world graph for one configuration <v_s, v_t, B>.

    Observation: {"path": (max_len,) vertex ids of P padded with -1, "remaining": (1,) B_r [m]}.
    """

    metadata = {"render_modes": []}

    def __init__(self, model: RewardModel, start: int, end: int, budget: float):
        self.model = model
        self.world = model.world
        self.start = int(start)
        self._configure(end, budget)
        n = self.world.n_vertices
        self.action_space = spaces.Discrete(n)
        self._nbr_mask = np.zeros((n, n), dtype=np.int8)
        for u, nb in enumerate(self.world.neighbours):
            self._nbr_mask[u, nb] = 1
        self.evaluator = model.evaluator(self.start)
        self._root = self.evaluator.mark()
        self.f0 = self.evaluator.f
        self.collected = 0.0
        self.done = True

    def _configure(self, end: int, budget: float) -> None:
        check_problem(self.model.world, self.start, end, budget)
        self.end, self.budget = int(end), float(budget)
        n = self.world.n_vertices
        self.max_len = max_walk_len(self.world, budget)
        self.observation_space = spaces.Dict({
            "path": spaces.Box(-1, n - 1, (self.max_len,), dtype=np.int64),
            "remaining": spaces.Box(0.0, self.budget, (1,), dtype=np.float64),
        })

    # -- state helpers ---------------------------------------------------------------------
    @property
    def path(self) -> list[int]:
        return self.evaluator.path

    @property
    def remaining(self) -> float:
        return self.budget - self.evaluator.cost

    def valid_actions(self) -> list[int]:
        """A'(P): neighbours a of v_k with Length(v_k, a) + ShortestPath(a, v_t) <= B_r."""
        u = self.path[-1]
        br = self.remaining + BUDGET_EPS
        el, sp = self.world.edge_length, self.world.shortest
        return [a for a in self.world.neighbours[u] if el[(u, a)] + sp[a, self.end] <= br]

    def is_valid(self, a: int) -> bool:
        u = self.path[-1]
        w = self.world.edge_length.get((u, int(a)))
        return w is not None and w + self.world.shortest[int(a), self.end] <= self.remaining + BUDGET_EPS

    def _obs(self) -> dict:
        p = np.full(self.max_len, -1, dtype=np.int64)
        p[: len(self.path)] = self.path
        return {"path": p, "remaining": np.array([max(self.remaining, 0.0)])}

    def _info(self, valid: bool = True) -> dict:
        vm = np.zeros(self.world.n_vertices, dtype=np.int8)
        vm[self.valid_actions()] = 1
        return {"action_mask": self._nbr_mask[self.path[-1]].copy(), "valid_mask": vm, "valid": valid,
                "f": self.evaluator.f, "cost": self.evaluator.cost}

    # -- gymnasium API ---------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """options {"end": v_t, "budget": B} re-targets the environment (same v_s): what a policy
        trained across configurations does between episodes."""
        super().reset(seed=seed)
        if options:
            self._configure(options.get("end", self.end), options.get("budget", self.budget))
        self.evaluator.rewind(self._root)
        self.collected = 0.0
        self.done = False
        return self._obs(), self._info()

    def step(self, action):
        if self.done:
            raise RuntimeError("the episode is over; call reset()")
        a = int(action)
        if self.is_valid(a):
            r = self.evaluator.step(a)
            self.collected += r
            self.done = a == self.end
            return self._obs(), float(r), self.done, False, self._info(True)
        # Algorithm 1's penalty branch: s' = s, r = -R_c, done
        r = -self.collected
        self.collected = 0.0
        self.done = True
        return self._obs(), float(r), True, False, self._info(False)
