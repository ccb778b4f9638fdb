"""Gaussian processes in float64: stationary kernels, exact inference, hyperparameter fitting.

One kernel is shared by all access points (the field of each AP is one output); each output has
its own constant mean, estimated in closed form (generalised least squares) for given kernel
hyperparameters. Noisy covariance = K + (noise_variance + jitter) I: ``jitter`` is a numerical
safeguard kept separate from the model's noise (scikit-learn calls it ``alpha``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.linalg import cho_factor, cho_solve, solve_triangular
from scipy.optimize import minimize
from scipy.spatial.distance import cdist

from robot_ipp.errors import UserError

KERNELS = ("exponential", "matern32", "matern52", "rbf")
DEFAULT_JITTER = 1e-10


@dataclass(frozen=True)
class Kernel:
    """A stationary covariance function.

    name: exponential (Matern-1/2) | matern32 | matern52 | rbf.
    variance: signal variance [dB^2]. lengthscale: [m]. noise_variance: reading noise [dB^2].
    jitter: added to the diagonal of every noisy covariance, for numerical safety [dB^2].
    """

    name: str
    variance: float
    lengthscale: float
    noise_variance: float
    jitter: float = DEFAULT_JITTER

    def __post_init__(self):
        if self.name not in KERNELS:
            raise UserError(f"unknown kernel '{self.name}'; choose one of {', '.join(KERNELS)}")
        for key in ("variance", "lengthscale", "noise_variance"):
            v = getattr(self, key)
            if not (np.isfinite(v) and v > 0):
                raise UserError(f"kernel {key} must be a positive number, got {v}")
        if not (self.jitter >= 0):
            raise UserError(f"kernel jitter must be >= 0, got {self.jitter}")

    @property
    def noise(self) -> float:
        """Effective diagonal term sigma^2 = noise_variance + jitter [dB^2]."""
        return self.noise_variance + self.jitter

    def __call__(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Latent covariance matrix k(a_i, b_j), a: (n, 2), b: (m, 2) [m] -> (n, m) [dB^2]."""
        return self.of_distance(cdist(np.atleast_2d(a), np.atleast_2d(b)))

    def of_distance(self, r: np.ndarray) -> np.ndarray:
        """k as a function of distance r [m] (any shape)."""
        s = r / self.lengthscale
        if self.name == "exponential":
            return self.variance * np.exp(-s)
        if self.name == "matern32":
            q = np.sqrt(3.0) * s
            return self.variance * (1.0 + q) * np.exp(-q)
        if self.name == "matern52":
            q = np.sqrt(5.0) * s
            return self.variance * (1.0 + q + q * q / 3.0) * np.exp(-q)
        return self.variance * np.exp(-0.5 * s * s)

    def to_json(self) -> dict:
        return asdict(self)


def _noisy_chol(kernel: Kernel, x: np.ndarray):
    k = kernel(x, x)
    k[np.diag_indices_from(k)] += kernel.noise
    return cho_factor(k, lower=True, check_finite=False)


def gls_mean(chol, y: np.ndarray) -> np.ndarray:
    """Per-output constant mean (m,) maximising the likelihood: (1' K^-1 y) / (1' K^-1 1)."""
    ones = np.ones(len(y))
    w = cho_solve(chol, ones, check_finite=False)
    return (w @ y) / (w @ ones)


def log_marginal_likelihood(kernel: Kernel, x: np.ndarray, y: np.ndarray, mean: np.ndarray | float | None = None) -> float:
    """Sum over outputs of log p(y_j | x, kernel) [nats].

    x: (n, 2) [m]; y: (n,) or (n, m) [dB]; mean: per-output constant(s), None for zero
    (pass ``gls_mean(...)`` for the likelihood-maximising constants).
    """
    y = np.asarray(y, dtype=np.float64)
    y2 = y[:, None] if y.ndim == 1 else y
    chol = _noisy_chol(kernel, x)
    r = y2 - (0.0 if mean is None else np.asarray(mean, dtype=np.float64))
    alpha = cho_solve(chol, r, check_finite=False)
    n, m = y2.shape
    logdet = 2.0 * np.log(np.diag(chol[0])).sum()
    return float(-0.5 * np.sum(r * alpha) - 0.5 * m * logdet - 0.5 * n * m * np.log(2 * np.pi))


@dataclass
class GPPosterior:
    """An exact GP conditioned on data; one kernel, per-output constant means.

    x: (n, 2) training inputs [m]; y: (n, m) targets [dB]; mean: (m,) constant means [dB].
    """

    kernel: Kernel
    x: np.ndarray
    y: np.ndarray
    mean: np.ndarray

    def __post_init__(self):
        self._chol = _noisy_chol(self.kernel, self.x)
        self._alpha = cho_solve(self._chol, self.y - self.mean, check_finite=False)

    @classmethod
    def fit(cls, kernel: Kernel, x: np.ndarray, y: np.ndarray, mean: str | np.ndarray = "gls") -> GPPosterior:
        """Condition on (x, y); mean "gls" (closed-form per-output constant), "zero" or an array."""
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        y = y[:, None] if y.ndim == 1 else y
        if isinstance(mean, str):
            mean = gls_mean(_noisy_chol(kernel, x), y) if mean == "gls" else np.zeros(y.shape[1])
        return cls(kernel, x, y, np.asarray(mean, dtype=np.float64))

    def predict(self, xs: np.ndarray, full_cov: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Posterior of the latent field at xs (N, 2) [m].

        Returns mean (N, m) [dB] and covariance (N, N) [dB^2] (the same for every output),
        or the variance (N,) when ``full_cov`` is False.
        """
        ks = self.kernel(xs, self.x)
        mu = self.mean + ks @ self._alpha
        v = solve_triangular(self._chol[0], ks.T, lower=True, check_finite=False)
        if full_cov:
            return mu, self.kernel(xs, xs) - v.T @ v
        return mu, np.maximum(self.kernel.variance - np.sum(v * v, axis=0), 0.0)

    def log_marginal_likelihood(self) -> float:
        return log_marginal_likelihood(self.kernel, self.x, self.y, self.mean)


def profile_lml(kernel: Kernel, x: np.ndarray, y: np.ndarray) -> float:
    """Log marginal likelihood with each output's constant mean at its GLS optimum."""
    chol = _noisy_chol(kernel, x)
    return log_marginal_likelihood(kernel, x, y, gls_mean(chol, y))


def fit_kernel(
    x: np.ndarray,
    y: np.ndarray,
    name: str,
    rng: np.random.Generator,
    restarts: int = 8,
    jitter: float = DEFAULT_JITTER,
    bounds: dict[str, tuple[float, float]] | None = None,
) -> Kernel:
    """Maximise the (mean-profiled) log marginal likelihood over variance, lengthscale, noise.

    Optimises in log space with scipy's L-BFGS-B within ``bounds`` from a data-scaled start and
    ``restarts`` random starts drawn from ``rng``; returns the best kernel found.
    x: (n, 2) [m]; y: (n, m) [dB], one column per access point.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    y = y[:, None] if y.ndim == 1 else y
    if len(x) < 3:
        raise UserError(f"need at least 3 pilot points to fit a kernel, have {len(x)}")
    var_y = float(np.var(y - y.mean(axis=0))) or 1.0
    span = float(np.max(cdist(x, x))) or 1.0
    b = {
        "variance": (1e-2 * var_y, 1e2 * var_y),
        "lengthscale": (1e-2 * span, 1e2 * span),
        "noise_variance": (1e-4 * var_y, 1e1 * var_y),
    }
    b.update(bounds or {})
    keys = ("variance", "lengthscale", "noise_variance")
    lb = np.log([b[k][0] for k in keys])
    ub = np.log([b[k][1] for k in keys])

    def make(theta):
        v, ell, noise = np.exp(theta)
        return Kernel(name, float(v), float(ell), float(noise), jitter)

    def loss(theta):
        try:
            return -profile_lml(make(theta), x, y)
        except np.linalg.LinAlgError:
            return np.inf

    starts = [np.clip(np.log([var_y, 0.3 * span, 0.1 * var_y]), lb, ub)]
    starts += [rng.uniform(lb, ub) for _ in range(restarts)]
    best = None
    for th0 in starts:
        res = minimize(loss, th0, method="L-BFGS-B", bounds=list(zip(lb, ub)))
        if np.isfinite(res.fun) and (best is None or res.fun < best.fun):
            best = res
    if best is None:
        raise UserError("kernel fit failed for every start; check the pilot data for NaNs or duplicates")
    return make(best.x)
