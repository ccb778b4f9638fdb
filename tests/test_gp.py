import numpy as np
import pytest
from scipy.optimize import OptimizeResult
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, Matern

from robot_ipp.errors import UserError
from robot_ipp.gp import KERNELS, GPPosterior, Kernel, fit_kernel, gls_mean, log_marginal_likelihood, profile_lml


def sk_kernel(k: Kernel):
    c = ConstantKernel(k.variance, constant_value_bounds="fixed")
    if k.name == "rbf":
        return c * RBF(k.lengthscale, length_scale_bounds="fixed")
    nu = {"exponential": 0.5, "matern32": 1.5, "matern52": 2.5}[k.name]
    return c * Matern(k.lengthscale, length_scale_bounds="fixed", nu=nu)


@pytest.fixture
def data():
    rng = np.random.default_rng(0)
    x = rng.uniform(0, 20, (25, 2))
    y = np.stack([np.sin(x[:, 0] / 3) * 8 + x[:, 1], np.cos(x[:, 1] / 4) * 5], axis=1) + rng.normal(0, 0.5, (25, 2))
    xs = rng.uniform(0, 20, (15, 2))
    return x, y, xs


@pytest.mark.parametrize("name", KERNELS)
def test_matches_scikit_learn(name, data):
    x, y, xs = data
    # a jitter large enough to tell apart: every noisy covariance carries noise_variance + jitter
    k = Kernel(name, variance=40.0, lengthscale=6.0, noise_variance=0.7, jitter=0.3)
    sk = GaussianProcessRegressor(sk_kernel(k), alpha=0.7 + 0.3, optimizer=None, normalize_y=False).fit(x, y)
    assert log_marginal_likelihood(k, x, y) == pytest.approx(sk.log_marginal_likelihood_value_, rel=1e-8, abs=1e-8)
    post = GPPosterior.fit(k, x, y, mean="zero")
    mu, cov = post.predict(xs)
    mu_sk, cov_sk = sk.predict(xs, return_cov=True)
    assert np.allclose(mu, mu_sk, rtol=1e-8, atol=1e-8)
    cov_sk = cov_sk[..., 0] if cov_sk.ndim == 3 else cov_sk
    assert np.allclose(cov, cov_sk, rtol=1e-8, atol=1e-8)
    _, var = post.predict(xs, full_cov=False)
    assert np.allclose(var, np.diag(cov), atol=1e-8)
    # the kernel itself, entry by entry
    assert np.allclose(k(x, xs), sk_kernel(k)(x, xs), rtol=1e-12, atol=1e-12)


def test_gls_mean_maximises_the_likelihood(data):
    x, y, _ = data
    k = Kernel("matern32", 30.0, 5.0, 0.5)
    post = GPPosterior.fit(k, x, y)
    best = log_marginal_likelihood(k, x, y, post.mean)
    assert best == pytest.approx(profile_lml(k, x, y))
    for dm in (-0.5, 0.5):
        assert log_marginal_likelihood(k, x, y, post.mean + np.array([dm, 0.0])) < best
        assert log_marginal_likelihood(k, x, y, post.mean + np.array([0.0, dm])) < best
    # a constant mean shift of the data shifts the GLS mean by the same amount
    from robot_ipp.gp import _noisy_chol

    assert np.allclose(gls_mean(_noisy_chol(k, x), y + 7.0), post.mean + 7.0)


@pytest.mark.parametrize("name, n, side", [("matern52", 120, 40.0), ("exponential", 300, 20.0)])
def test_fit_recovers_known_hyperparameters(name, n, side):
    """Data drawn from a known GP (10 outputs sharing the kernel): the fit lands near the truth.
    (The exponential kernel's nugget is only identifiable from densely spaced data.)"""
    rng = np.random.default_rng(1)
    x = rng.uniform(0, side, (n, 2))
    true = Kernel(name, 100.0, 10.0, 2.0)
    kxx = true(x, x) + true.noise * np.eye(len(x))
    y = np.linalg.cholesky(kxx) @ rng.standard_normal((len(x), 10)) - 70.0
    fit = fit_kernel(x, y, name, np.random.default_rng(0), restarts=3)
    assert fit.variance == pytest.approx(100.0, rel=0.4)
    assert fit.lengthscale == pytest.approx(10.0, rel=0.4)
    assert fit.noise_variance == pytest.approx(2.0, rel=0.4)
    assert profile_lml(fit, x, y) >= profile_lml(true, x, y)
    again = fit_kernel(x, y, name, np.random.default_rng(0), restarts=3)
    assert again == fit


def test_fit_keeps_the_best_of_every_start(data, monkeypatch):
    """fit_kernel runs its optimiser from the data-scaled start and from each of ``restarts``
    random starts, and returns the kernel of the lowest loss among them. Here the optimiser stays
    where it starts (each start's loss as it is), so the starts' results differ and only the
    lowest is right; scipy's L-BFGS-B from these starts all reach one optimum on this data."""
    import robot_ipp.gp as gp

    runs = []

    def stay(fun, x0, **kw):
        runs.append(OptimizeResult(x=np.asarray(x0, dtype=np.float64), fun=float(fun(x0))))
        return runs[-1]

    monkeypatch.setattr(gp, "minimize", stay)
    x, y, _ = data
    fit = fit_kernel(x, y[:, :1], "matern32", np.random.default_rng(3), restarts=4)
    assert len(runs) == 5 and len({r.fun for r in runs}) == 5
    best = min(runs, key=lambda r: r.fun)
    assert (fit.variance, fit.lengthscale, fit.noise_variance) == pytest.approx(tuple(np.exp(best.x)), rel=1e-12)
    assert -profile_lml(fit, x, y[:, :1]) == pytest.approx(best.fun, rel=1e-9)


def test_float64_and_jitter():
    k = Kernel("rbf", 1.0, 1.0, 1e-12, jitter=1e-6)
    x = np.zeros((3, 2))  # identical inputs: singular without jitter
    post = GPPosterior.fit(k, x, np.ones(3))
    mu, cov = post.predict(np.zeros((1, 2)))
    assert mu.dtype == np.float64 and cov.dtype == np.float64
    assert mu[0, 0] == pytest.approx(1.0, abs=1e-5)


@pytest.mark.parametrize("kw, msg", [({"name": "cubic"}, "unknown kernel"), ({"variance": 0.0}, "variance"),
                                     ({"lengthscale": -1.0}, "lengthscale"), ({"noise_variance": float("nan")}, "noise")])
def test_bad_kernels(kw, msg):
    args = {"name": "exponential", "variance": 1.0, "lengthscale": 1.0, "noise_variance": 1.0} | kw
    with pytest.raises(UserError, match=msg):
        Kernel(**args)


def test_the_diagonal_variance_is_the_full_covariances_and_only_clipped_below_zero():
    """predict(full_cov=False) is the diagonal of the full posterior covariance, also where it is
    tiny (at an observed point with little noise: about the noise, 1e-8 of a unit prior), clipped
    only where rounding takes it below zero."""
    k = Kernel("rbf", 1.0, 2.0, 1e-8, jitter=0.0)
    x = np.array([[0.0, 0.0], [3.0, 0.0], [0.0, 4.0]])
    post = GPPosterior.fit(k, x, np.array([1.0, -1.0, 0.5]), mean="zero")
    xs = np.concatenate([x, [[1.0, 1.0], [10.0, 10.0]]])
    _, cov = post.predict(xs)
    _, var = post.predict(xs, full_cov=False)
    assert np.allclose(var, np.maximum(np.diag(cov), 0.0), rtol=1e-6, atol=1e-12)
    assert np.all(var[:3] < 1e-7) and np.all(var >= 0.0)
    assert var[4] == pytest.approx(1.0, rel=1e-6)  # far from the data: the prior variance
