import numpy as np
import pytest

from robot_ipp.errors import UserError
from robot_ipp.gp import Kernel
from robot_ipp.reward import (
    IncrementalMI,
    RewardModel,
    arc_samples,
    entropy_of_variance,
    mi_direct,
    pilot_posterior,
    world_kernel,
)
from robot_ipp.world import load_world
from tests.conftest import small_spec, write_world


def random_walk(world, start, steps, rng):
    p = [start]
    for _ in range(steps):
        p.append(int(rng.choice(world.neighbours[p[-1]])))
    return p


def mi_joint(kernel, xv, xa):
    """Third, independent form: MI = 1/2 (ln|S_V| + ln|S_A| - ln|S_VA|) on the joint covariance."""
    x = np.concatenate([xv, xa])
    s = kernel(x, x) + kernel.noise * np.eye(len(x))
    n = len(xv)
    ld = lambda m: np.linalg.slogdet(m)[1]  # noqa: E731
    return 0.5 * (ld(s[:n, :n]) + ld(s[n:, n:]) - ld(s))


def test_arc_samples_closed_forms():
    xy = np.array([[0.0, 0.0], [2.5, 0.0]])
    s = arc_samples(xy, 0.5)
    assert s.tolist() == [[0.0, 0.0], [0.5, 0.0], [1.0, 0.0], [1.5, 0.0], [2.0, 0.0], [2.5, 0.0]]
    assert arc_samples(xy[:1], 0.5).tolist() == [[0.0, 0.0]]  # the start vertex is sampled
    # the counter runs on across vertices: 1.5 m then 1.5 m with d = 1
    s = arc_samples(np.array([[0.0, 0.0], [1.5, 0.0], [1.5, 1.5]]), 1.0)
    assert np.allclose(s, [[0, 0], [1, 0], [1.5, 0.5], [1.5, 1.5]])
    # revisits sample again
    s = arc_samples(np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]]), 1.0)
    assert s.tolist() == [[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]]


def test_samples_are_d_apart_along_the_walk(area_two):
    model = RewardModel.for_world(area_two, "paper")
    path = random_walk(area_two, 0, 30, np.random.default_rng(3))
    s = model.samples(path)
    cost = area_two.check_path(path)
    assert len(s) == int(np.floor(cost / 1.0 + 1e-9)) + 1
    # each sample lies on the walk's polyline at arc length k*d
    seg = np.diff(area_two.vertices[path], axis=0)
    cum = np.concatenate([[0], np.cumsum(np.linalg.norm(seg, axis=1))])
    for k, p in enumerate(s):
        j = min(np.searchsorted(cum, k * 1.0, side="right") - 1, len(seg) - 1)
        t = (k - cum[j]) / (cum[j + 1] - cum[j])
        assert np.allclose(p, area_two.vertices[path[j]] + t * seg[j], atol=1e-12)


def test_closed_form_one_vertex_one_sample():
    k = Kernel("exponential", 4.0, 2.0, 0.5)
    xv = np.array([[0.0, 0.0]])
    xa = np.array([[1.0, 0.0]])
    c = 4.0 * np.exp(-0.5)
    expect = 0.5 * np.log((4.0 + k.noise) / (4.0 + k.noise - c * c / (4.0 + k.noise)))
    assert mi_direct(k, xv, xa) == pytest.approx(expect, rel=1e-12)
    inc = IncrementalMI(k, xv, np.zeros((0, 2)))
    inc.push(xa)
    assert inc.mi == pytest.approx(expect, rel=1e-12)


@pytest.mark.parametrize("name", ["area_one", "area_two"])
@pytest.mark.parametrize("preset", ["paper", "fitted"])
def test_incremental_equals_direct_on_random_walks(name, preset):
    world = load_world(name)
    model = RewardModel.for_world(world, preset)
    rng = np.random.default_rng(7)
    ev = model.evaluator(0)
    root = ev.mark()
    for _ in range(4):
        ev.rewind(root)
        path = random_walk(world, 0, int(rng.integers(5, 25)), rng)
        total = ev.f
        for i, v in enumerate(path[1:], start=2):
            r = ev.step(v)
            total += r
            direct = model.f_direct(path[:i])
            assert ev.f == pytest.approx(direct, rel=1e-9)
            assert total == pytest.approx(direct, rel=1e-9)
        xa = np.concatenate([model.samples(path), world.pilot])
        assert model.f_direct(path) == pytest.approx(mi_joint(model.kernel, world.vertices, xa), rel=1e-9)


def test_an_edge_crossed_at_another_phase_is_not_served_from_the_cache(area_two):
    """The evaluators of one model share each edge's prior blocks (``RewardModel.block_cache``),
    keyed by where the edge's first sample falls on it. On area_two (d = 1 m; edges of 1.5 m and
    4.5 m among others) an edge reached after a whole or a half metre carries its samples at other
    points: every pair below crosses u -> v first from u, then after a half-metre edge into u, both
    from one model, and each must equal the direct formula (a key without the phase served the
    first crossing's samples: [31, 14, 15] scored 17.04 nats for 16.40)."""
    model = RewardModel.for_world(area_two, "paper")
    d = area_two.sample_interval
    pairs = []
    for u, v in sorted(area_two.edge_length):
        for x in area_two.neighbours[u]:
            offset = area_two.edge_length[(x, u)] % d
            if u < v and x != v and min(offset, d - offset) > 0.25 * d:  # u reached off the sample grid
                pairs.append(([u, v], [x, u, v]))
    assert ([14, 15], [31, 14, 15]) in pairs and len(pairs) >= 20
    for first, second in pairs:
        for path in (first, second):
            ev = model.evaluator(path[0])
            for v in path[1:]:
                ev.step(v)
            assert ev.f == pytest.approx(model.f_direct(path), rel=1e-9), path


def test_mi_is_nonnegative_and_monotone(area_one):
    model = RewardModel.for_world(area_one, "paper")
    ev = model.evaluator(0)
    assert ev.f > 0  # pilot data + the start sample already inform
    prev = ev.f
    for v in random_walk(area_one, 0, 30, np.random.default_rng(0))[1:]:
        r = ev.step(v)
        assert r >= -1e-12
        assert ev.f >= prev - 1e-12
        prev = ev.f
    # no data at all: zero information
    assert mi_direct(model.kernel, area_one.vertices, np.zeros((0, 2))) == 0.0
    empty = IncrementalMI(model.kernel, area_one.vertices, np.zeros((0, 2)))
    assert empty.mi == 0.0


def test_rewind_restores_an_earlier_prefix_exactly(area_two):
    model = RewardModel.for_world(area_two, "paper")
    ev = model.evaluator(0)
    for v in (1, 3, 5):
        ev.step(v)
    mark = ev.mark()
    f_mark = ev.f
    for v in (7, 9, 15, 16):
        ev.step(v)
    ev.rewind(mark)
    assert ev.path == [0, 1, 3, 5] and ev.f == f_mark
    branch = [ev.step(v) for v in (4, 2)]
    fresh = model.evaluator(0)
    for v in (1, 3, 5):
        fresh.step(v)
    assert branch == pytest.approx([fresh.step(4), fresh.step(2)], rel=1e-12)
    assert ev.f == pytest.approx(model.f_direct([0, 1, 3, 5, 4, 2]), rel=1e-9)


def test_capacity_grows(area_one):
    model = RewardModel.for_world(area_one, "paper")
    path = random_walk(area_one, 0, 60, np.random.default_rng(1))  # 150 m: > 64 spare rows
    assert model.f(path) == pytest.approx(model.f_direct(path), rel=1e-9)


def test_not_multiplied_by_access_points(tmp_path):
    base = small_spec()
    w1 = load_world(write_world(tmp_path / "a", base))
    w3 = load_world(write_world(tmp_path / "b", small_spec(access_points=[[8.0, 3.0], [8.0, 1.0], [6.0, 5.0]])))
    p = [0, 1, 3]
    assert RewardModel.for_world(w1, "paper").f_direct(p) == RewardModel.for_world(w3, "paper").f_direct(p)


def test_world_kernel_presets(area_one, tmp_path):
    assert world_kernel(area_one).lengthscale == 23.86  # paper worlds default to the paper preset
    fitted = world_kernel(area_one, "fitted")
    assert fitted == world_kernel(area_one, "fitted")  # deterministic
    assert fitted.name == "exponential" and fitted != world_kernel(area_one, "paper")
    with pytest.raises(UserError, match="unknown kernel preset"):
        world_kernel(area_one, "best")
    w = load_world(write_world(tmp_path / "w", small_spec(kernel={"default": "fitted"})))
    with pytest.raises(UserError, match="no 'paper' kernel"):
        world_kernel(w, "paper")


def test_entropy_of_a_reading_is_the_normal_distributions(area_one):
    """``world render``'s entropy layer: the differential entropy of a noisy reading, latent
    variance plus the reading noise, as scipy's normal distribution gives it."""
    from scipy.stats import norm

    kernel = world_kernel(area_one, "paper")
    _, var = pilot_posterior(area_one, kernel).predict(area_one.vertices, full_cov=False)
    want = norm(scale=np.sqrt(var + kernel.noise)).entropy()
    assert np.allclose(entropy_of_variance(var, kernel.noise), want, rtol=1e-12)
    assert np.allclose(entropy_of_variance(np.zeros(2), 0.25), norm(scale=0.5).entropy(), rtol=1e-12)
