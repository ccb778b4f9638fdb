"""The MI reward f_D(P) of the paper (eq. fD): samples every d metres along a walk.

f_D(P) = MI(y_V; y_S u y_D)
       = 1/2 ln|K_VV + s2 I| - 1/2 ln|K_VV + s2 I - K_VA (K_AA + s2 I)^-1 K_AV|     [nats]

with A = path samples S u pilot locations D, s2 the noise variance (readings at V are noisy too).
f_D depends on locations only, never on readings, and is one field's MI under the shared kernel
(not multiplied by the number of access points).

Two evaluators:
- ``mi_direct``: the formula above, from scratch.
- ``IncrementalMI``: the same number through the symmetric form
  MI = 1/2 ln|Sigma_AA| - 1/2 ln|Sigma_AA|V|, keeping growing Cholesky factors (as their inverses)
  of both |A|x|A| matrices. Appending k samples costs O(k (|A|^2 + |A||V|)) and no
  refactorisation; the factors are prefix-structured, so ``truncate`` rewinds to any earlier
  length for free (depth-first search reuses a prefix's state down the stack).
  A posterior over V alone cannot give the covariance of a new off-vertex sample exactly, hence
  the |A| terms; with |A| in the low hundreds they cost less than the Python call overhead.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_triangular
from scipy.linalg.lapack import dpotrf, dtrtri

from robot_ipp.errors import UserError
from robot_ipp.field import RSSField, pilot_data
from robot_ipp.gp import GPPosterior, Kernel, fit_kernel
from robot_ipp.world import World

#: sample positions are arc lengths k*d <= C(P) (1 + EPS_ARC): a float guard at exact multiples
EPS_ARC = 1e-9
PRESETS = ("paper", "fitted")


def world_kernel(world: World, preset: str | None = None) -> Kernel:
    """The kernel a world's paths are scored with.

    preset "paper": the values in the world file (the paper's calibration);
    "fitted": maximum-likelihood fit to the world's pilot data (seeded, deterministic);
    None: the world's default (its file's kernel.default, else "fitted").
    """
    spec = world.kernel
    preset = preset or spec.get("default", "fitted")
    if preset not in PRESETS:
        raise UserError(f"unknown kernel preset '{preset}'; use --kernel paper or --kernel fitted")
    if preset == "paper":
        p = spec.get("paper")
        if not isinstance(p, dict):
            raise UserError(f"world {world.name} has no 'paper' kernel preset; use --kernel fitted")
        try:
            return Kernel(str(p["name"]), float(p["variance"]), float(p["lengthscale"]), float(p["noise_variance"]),
                          float(p.get("jitter", 1e-10)))
        except (KeyError, TypeError, ValueError):
            raise UserError(f"world {world.name}: the paper kernel needs name, variance, lengthscale, noise_variance") from None
    name = str(spec.get("fitted_name", "exponential"))
    field = RSSField(world)
    x, y = pilot_data(world, field)
    return fit_kernel(x, y, name, np.random.default_rng([field.seed, 2]))


def arc_samples(xy: np.ndarray, d: float) -> np.ndarray:
    """Sample positions (n, 2) [m] at arc length 0, d, 2d, ... <= C along the polyline xy (L, 2)."""
    xy = np.asarray(xy, dtype=np.float64)
    seg = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    n = int(np.floor(cum[-1] / d + EPS_ARC)) + 1
    s = np.arange(n) * d
    if len(seg) == 0:
        return xy[:1].copy()
    idx = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1)
    t = (s - cum[idx]) / seg[idx]
    return xy[idx] + t[:, None] * (xy[idx + 1] - xy[idx])


def mi_direct(kernel: Kernel, xv: np.ndarray, xa: np.ndarray) -> float:
    """MI(y_V; y_A) [nats] from the formula, xv: (n, 2), xa: (m, 2) [m]."""
    s2 = kernel.noise
    kvv = kernel(xv, xv) + s2 * np.eye(len(xv))
    if len(xa) == 0:
        return 0.0
    kaa = kernel(xa, xa) + s2 * np.eye(len(xa))
    kva = kernel(xv, xa)
    la = np.linalg.cholesky(kaa)
    w = solve_triangular(la, kva.T, lower=True, check_finite=False)
    post = kvv - w.T @ w
    return float(np.log(np.diag(np.linalg.cholesky(kvv))).sum() - np.log(np.diag(np.linalg.cholesky(post))).sum())


class IncrementalMI:
    """MI(y_V; y_A) for a growing sample set A, exact, with cheap rewind.

    kernel: shared kernel; xv: (n, 2) vertex positions [m]; xd: (p, 2) pilot locations [m],
    pushed first and never rewound past.

    State: R = L^-1 with L L' = K_AA + s2 I (lower triangular, grows by rows), Z = L^-1 K_AV
    (grows by rows), and H^-1 = (K_VV + s2 I - Z'Z)^-1, the inverse of y_V's posterior covariance,
    one array per push on a stack. Adding samples n with noisy prior covariance C:

        l = R k_An,  S1 = C - l'l = Var(y_n | y_A),  c = k_Vn - Z' l = Cov(f_V, f_n | y_A),
        S2 = S1 - c' H^-1 c = Var(y_n | y_A, y_V),   gain = 1/2 ln|S1| - 1/2 ln|S2|,
        H'^-1 = H^-1 + H^-1 c S2^-1 c' H^-1  (Woodbury).

    which is MI's chain rule: MI(y_V; y_A, y_n) - MI(y_V; y_A) = H(y_n | y_A) - H(y_n | y_A, y_V).
    """

    _x: np.ndarray  # (capacity, 2) sample positions [m], the first n in use
    _z: np.ndarray  # (capacity, n_vertices) rows of Z
    _r: np.ndarray  # (capacity, capacity) R, lower triangular
    _mi: np.ndarray  # (capacity + 1,) MI [nats] after each prefix of the samples

    def __init__(self, kernel: Kernel, xv: np.ndarray, xd: np.ndarray, capacity: int = 256):
        self.kernel = kernel
        self.s2 = kernel.noise
        self.xv = np.asarray(xv, dtype=np.float64)
        nv = len(self.xv)
        self.n = 0
        self._alloc(max(capacity, len(xd) + 8))
        self._hinv = [(0, np.linalg.inv(kernel(self.xv, self.xv) + self.s2 * np.eye(nv)))]
        self.n_fixed = 0
        if len(xd):
            self.push(np.asarray(xd, dtype=np.float64))
        self.n_fixed = self.n

    def _alloc(self, cap: int) -> None:
        nv = len(self.xv)
        x, z, r, mi = np.zeros((cap, 2)), np.zeros((cap, nv)), np.zeros((cap, cap)), np.zeros(cap + 1)
        if self.n:
            n = self.n
            x[:n], z[:n], mi[: n + 1], r[:n, :n] = self._x[:n], self._z[:n], self._mi[: n + 1], self._r[:n, :n]
        self._x, self._z, self._r, self._mi = x, z, r, mi
        self.capacity = cap

    @property
    def mi(self) -> float:
        """MI(y_V; y_A) [nats] of the current sample set."""
        return float(self._mi[self.n])

    def prior_blocks(self, xn: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(k(xn, V) (k, |V|), k(xn, xn) + s2 I (k, k)): the parts of a push that depend on xn only."""
        knn = self.kernel(xn, xn)
        knn[np.diag_indices(len(xn))] += self.s2
        return self.kernel(xn, self.xv), knn

    def push(self, xn: np.ndarray, blocks: tuple[np.ndarray, np.ndarray] | None = None) -> float:
        """Add samples xn (k, 2) [m]; returns the MI gain [nats].

        blocks: ``prior_blocks(xn)`` if the caller has them cached.
        """
        k = len(xn)
        if k == 0:
            return 0.0
        n = self.n
        if n + k > self.capacity:
            self._alloc(2 * (n + k))
        knv, knn = self.prior_blocks(xn) if blocks is None else blocks
        r = self._r[:n, :n]
        lt = self.kernel(xn, self._x[:n]) @ r.T  # (k, n) = (R k_An)'
        s1 = knn - lt @ lt.T
        ct = knv - lt @ self._z[:n]  # (k, |V|) = c'
        hinv = self._hinv[-1][1]
        gt = ct @ hinv  # (k, |V|) = (H^-1 c)'
        l1, info1 = dpotrf(s1, lower=1, clean=1)
        l2, info2 = dpotrf(s1 - gt @ ct.T, lower=1, clean=1)
        if info1 or info2:
            raise np.linalg.LinAlgError("sample covariance is not positive definite; raise the kernel jitter")
        inv1 = dtrtri(l1, lower=1)[0]
        inv2g = dtrtri(l2, lower=1)[0] @ gt  # L2^-1 G'
        self._r[n : n + k, :n] = -inv1 @ (lt @ r)
        self._r[n : n + k, n : n + k] = inv1
        self._z[n : n + k] = inv1 @ ct
        self._x[n : n + k] = xn
        self._hinv.append((n + k, hinv + inv2g.T @ inv2g))
        gain = float(np.log(np.diag(l1)).sum() - np.log(np.diag(l2)).sum())
        self._mi[n + k] = self._mi[n] + gain
        self.n = n + k
        return gain

    def truncate(self, n: int) -> None:
        """Rewind to the first n samples, n being a length the set had after some push."""
        if not (self.n_fixed <= n <= self.n):
            raise ValueError(f"cannot truncate to {n} (fixed {self.n_fixed}, have {self.n})")
        while self._hinv[-1][0] > n:
            self._hinv.pop()
        if self._hinv[-1][0] != n:
            raise ValueError(f"{n} samples is not a length this evaluator passed through")
        self.n = n


@dataclass(frozen=True)
class WalkMark:
    """Where a PathEvaluator was; ``rewind`` returns there."""

    length: int
    cost: float
    n_samples: int


class PathEvaluator:
    """f_D of a walk grown one vertex at a time (the reward planners use).

    ``step(v)`` appends vertex v and returns r = f(P + [v]) - f(P) [nats]; ``mark``/``rewind``
    restore an earlier prefix at no cost.
    """

    def __init__(self, model: RewardModel, start: int):
        self.model = model
        self.mi_state = IncrementalMI(model.kernel, model.xv, model.xd, capacity=model.capacity_hint)
        self.path = [int(start)]
        self.cost = 0.0
        self.n_samples = 1
        self.mi_state.push(model.xv[start : start + 1])

    @property
    def f(self) -> float:
        """f_D(P) [nats] of the current walk."""
        return self.mi_state.mi

    def samples_for_step(self, v: int) -> tuple[np.ndarray, float, int]:
        """New sample positions (k, 2) [m] if v were appended, with the new cost and sample count."""
        u = self.path[-1]
        w = self.model.world.edge_length[(u, v)]
        cost = self.cost + w
        n_new = int(np.floor(cost / self.model.d + EPS_ARC)) + 1
        s = np.arange(self.n_samples, n_new) * self.model.d
        t = ((s - self.cost) / w)[:, None]
        pu, pv = self.model.xv[u], self.model.xv[v]
        return pu + t * (pv - pu), cost, n_new

    def step(self, v: int) -> float:
        """Append vertex v (a neighbour of the last one); returns the reward f(P + [v]) - f(P) [nats]."""
        xs, cost, n_new = self.samples_for_step(v)
        # an edge's samples depend only on (u, v) and where the first one falls on it
        key = (self.path[-1], v, n_new - self.n_samples, round((self.n_samples * self.model.d - self.cost) * 1e9))
        blocks = self.model.block_cache.get(key)
        if blocks is None and len(xs):
            blocks = self.model.block_cache[key] = self.mi_state.prior_blocks(xs)
        gain = self.mi_state.push(xs, blocks)
        self.path.append(int(v))
        self.cost, self.n_samples = cost, n_new
        return gain

    def mark(self) -> WalkMark:
        return WalkMark(len(self.path), self.cost, self.n_samples)

    def rewind(self, m: WalkMark) -> None:
        del self.path[m.length :]
        self.cost, self.n_samples = m.cost, m.n_samples
        self.mi_state.truncate(self.mi_state.n_fixed + m.n_samples)


class RewardModel:
    """A world's reward: vertex and pilot positions, sample interval and kernel."""

    def __init__(self, world: World, kernel: Kernel):
        self.world = world
        self.kernel = kernel
        self.xv = world.vertices
        self.xd = world.pilot
        self.d = world.sample_interval
        self.capacity_hint = len(self.xd) + 64
        #: (u, v, n_new, phase) -> prior blocks of that edge's samples, shared by all evaluators
        self.block_cache: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}

    @classmethod
    def for_world(cls, world: World, preset: str | None = None) -> RewardModel:
        return cls(world, world_kernel(world, preset))

    def samples(self, path: list[int]) -> np.ndarray:
        """Sample positions (n, 2) [m] along a walk."""
        return arc_samples(self.xv[np.asarray(path)], self.d)

    def f_direct(self, path: list[int]) -> float:
        """f_D(P) [nats] by the direct formula."""
        xa = np.concatenate([self.samples(path), self.xd])
        return mi_direct(self.kernel, self.xv, xa)

    def evaluator(self, start: int) -> PathEvaluator:
        return PathEvaluator(self, start)

    def f(self, path: list[int]) -> float:
        """f_D(P) [nats] by the incremental evaluator."""
        ev = self.evaluator(path[0])
        for v in path[1:]:
            ev.step(v)
        return ev.f


def pilot_posterior(world: World, kernel: Kernel) -> GPPosterior:
    """The GP of the world's field given its pilot survey only (what a planner knows)."""
    x, y = pilot_data(world)
    return GPPosterior.fit(kernel, x, y)


def entropy_of_variance(var: np.ndarray, noise: float) -> np.ndarray:
    """Differential entropy [nats] of a noisy reading with latent variance var [dB^2]."""
    return 0.5 * np.log(2 * np.pi * np.e * (np.asarray(var) + noise))
