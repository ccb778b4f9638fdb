import itertools

import numpy as np
import pytest
import torch

from robot_ipp.env import IPPEnv
from robot_ipp.errors import UserError
from robot_ipp.planners import Problem, make_options, run_planner
from robot_ipp.planners.local_search import ClimbRule
from robot_ipp.planners.rl import (
    BudgetContext,
    QNet,
    RLOptions,
    check_options,
    epsilon,
    explore,
    load_checkpoint,
    normalised_coords,
    vertex_correlation,
)
from robot_ipp.reward import RewardModel


def v1_options(**kw):
    """The RL options of the v1 defaults (``RLOptions.V1``: one best walk imitated, no Go-Explore, no
    climb) with ``kw``: the tests of one mechanism below isolate it from the six search defaults."""
    return make_options("rl", **{**RLOptions.V1, **kw})


@pytest.fixture(scope="module")
def model(area_one):
    return RewardModel.for_world(area_one, "paper")


@pytest.fixture(scope="module")
def brute_optima(model):
    """In-test brute force (exhaustive DFS) for the CI optimality check."""
    out = {}
    for end in (0, 26):
        for b in (20.0, 25.0):
            out[(end, b)] = run_planner("brute", Problem(model, 0, end, b), np.random.default_rng(0))
    return out


@pytest.mark.parametrize("budget_input,visits,coverage", [(False, False, False), (True, False, False), (True, True, False),
                                                         (True, False, True), (True, True, True)])
def test_qnet_step_by_step_equals_full_sequence(model, budget_input, visits, coverage):
    torch.manual_seed(0)
    problem = Problem(model, 0, 0, 20.0)
    net = QNet(normalised_coords(problem), hidden=16, embed=8, budget=BudgetContext.of(problem) if budget_input else None,
               visits=visits, coverage=vertex_correlation(problem) if coverage else None)
    seq = torch.tensor([[0, 1, 3, 4, 7]])
    full = net(seq)[0]
    q, hc = net.step(seq[:, 0])
    steps = [q[0]]
    for t in range(1, 5):
        q, hc = net.step(seq[:, t], hc)
        steps.append(q[0])
    assert torch.allclose(torch.stack(steps), full, atol=1e-6)
    assert full.shape == (5, model.world.n_vertices)


def test_coverage_map_is_the_tanh_of_summed_kernel_correlations(model):
    """The head's coverage input at each step, against the kernel evaluated pair by pair in float64."""
    problem = Problem(model, 0, 0, 20.0)
    net = QNet(normalised_coords(problem), hidden=8, embed=4, coverage=vertex_correlation(problem))
    walk = [0, 1, 3, 1, 0]  # a revisit counts again
    captured = []
    net.head.register_forward_hook(lambda mod, inp, out: captured.append(inp[0].detach()))
    net(torch.tensor([walk]))
    got = captured[0][0, :, 8:].double().numpy()  # after the 8 LSTM outputs
    xv, k = model.xv, model.kernel
    n = model.world.n_vertices
    for t in range(len(walk)):
        for u in range(n):
            s = sum(float(k(xv[u:u + 1], xv[v:v + 1])[0, 0] / k(xv[u:u + 1], xv[u:u + 1])[0, 0]) for v in walk[: t + 1])
            assert got[t, u] == pytest.approx(np.tanh(s), abs=1e-6)
    assert got.shape == (len(walk), n) and got[0, 0] == pytest.approx(np.tanh(1.0), abs=1e-6)


def test_coverage_input_off_leaves_the_default_network_as_it_was(model):
    """The option adds layers' weights only when on, so the defaults' runs plan as before it existed:
    the default network's initial weights under seed 0 are those the code before the option drew
    (golden sums, from commit 4e543a4)."""
    problem = Problem(model, 0, 0, 20.0)
    torch.manual_seed(0)
    off = QNet(normalised_coords(problem), hidden=8, embed=4, budget=BudgetContext.of(problem))
    golden = {"embed.0.weight": -1.3448340893, "lstm.weight_ih_l0": -0.3699064474, "lstm.weight_hh_l0": 0.4649875694,
              "head.weight": 0.5457242977, "head.bias": 0.4560894426, "value.weight": -0.1892363764,
              "value.bias": 0.3017486632}
    params = off.state_dict()
    for name, total in golden.items():
        assert float(params[name].double().sum()) == pytest.approx(total, abs=1e-8), name
    torch.manual_seed(0)
    on = QNet(normalised_coords(problem), hidden=8, embed=4, budget=BudgetContext.of(problem),
              coverage=vertex_correlation(problem))
    n = model.world.n_vertices
    assert on.head.in_features == 8 + n and off.head.in_features == 8 and "correlation" in on.state_dict()
    assert "correlation" not in params


def test_budget_features_are_remaining_budget_and_slack(model):
    problem = Problem(model, 0, 26, 30.0)
    net = QNet(normalised_coords(problem), hidden=8, embed=4, budget=BudgetContext.of(problem))
    walk = [0, 1, 3, 4]
    w = model.world
    spent = torch.tensor([[w.check_path(walk[: i + 1]) for i in range(len(walk))]], dtype=torch.float32)
    feats = net._features(torch.tensor([walk]), spent)[0]
    rem = (30.0 - spent[0]) / 30.0
    assert torch.allclose(feats[:, 2], rem)
    assert torch.allclose(feats[:, 3], rem - torch.tensor(w.shortest[walk, 26], dtype=torch.float32) / 30.0)


def test_constrained_exploration_never_leaves_a_prime(model):
    env = IPPEnv(model, 0, 26, 25.0)
    rng = np.random.default_rng(0)
    for _ in range(200):
        env.reset()
        visited = {0}
        done = False
        while not done:
            valid = env.valid_actions()
            a = explore(env, visited, naive=False, rng=rng)
            assert a in valid
            fresh = [v for v in valid if v not in visited]
            if fresh:
                assert a in fresh  # unvisited vertices first
            _, _, done, _, info = env.step(a)
            visited.add(a)
        assert info["valid"] and env.path[-1] == 26


def test_naive_exploration_picks_any_neighbour(model):
    env = IPPEnv(model, 0, 0, 10.0)
    rng = np.random.default_rng(0)
    invalid = 0
    for _ in range(200):
        env.reset()
        done = False
        while not done:
            a = explore(env, set(), naive=True, rng=rng)
            assert a in model.world.neighbours[env.path[-1]]
            _, _, done, _, info = env.step(a)
        invalid += not info["valid"]
    assert invalid > 0  # budget is ignored, so some episodes break it


def test_epsilon_schedule():
    o = RLOptions(episodes=5000)
    assert RLOptions().episodes is None  # 5000 unless a resumed run says otherwise
    assert epsilon(o, 0) == pytest.approx(0.9)
    assert epsilon(o, 1250) == pytest.approx(0.55)
    assert epsilon(o, 2500) == pytest.approx(0.2) and epsilon(o, 4999) == pytest.approx(0.2)
    assert epsilon(RLOptions(episodes=400), 200) == pytest.approx(0.2)  # short runs decay by half-way
    paper = RLOptions(episodes=5000, eps_end=0.1)  # the paper's schedule: 0.9 -> 0.1 by epoch 50
    assert epsilon(paper, 1250) == pytest.approx(0.5) and epsilon(paper, 2500) == pytest.approx(0.1)


@pytest.mark.parametrize("end", [0, 26])
@pytest.mark.parametrize("budget", [20.0, 25.0])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rl_finds_the_brute_force_optimum(model, brute_optima, end, budget, seed):
    opt = brute_optima[(end, budget)]
    res = run_planner("rl", Problem(model, 0, end, budget), np.random.default_rng(seed), make_options("rl", episodes=2000))
    assert res.mi == pytest.approx(opt.mi, rel=1e-9)
    assert res.mi == pytest.approx(model.f_direct(res.path), rel=1e-9)
    assert res.path[0] == 0 and res.path[-1] == end and res.cost <= budget + 1e-9


def test_same_seed_same_path_and_curve(model):
    def go(seed):
        return run_planner("rl", Problem(model, 0, 26, 25.0), np.random.default_rng(seed), make_options("rl", episodes=150))

    a, b = go(5), go(5)
    assert a.path == b.path and a.mi == b.mi
    assert [r["avg_reward"] for r in a.extra["curve"]] == [r["avg_reward"] for r in b.extra["curve"]]


@pytest.mark.parametrize("extra", [{}, {"go_explore_min_steps": 0}, RLOptions.V1, {**RLOptions.V1, "go_explore": 3},
                                   {**RLOptions.V1, "imitate_elites": 3}, {**RLOptions.V1, "coverage_input": True}],
                         ids=["defaults", "defaults-returning", "v1", "v1-go_explore3", "v1-imitate_elites3", "v1-coverage_input"])
def test_checkpoint_resume_equals_uninterrupted_run(model, tmp_path, extra):
    """extra: Go-Explore's archive, and the basins' best walks, are part of the saved state too. The
    defaults' 200 episodes train 120 and climb 80 trials: stopped at 100, the resumed run trains the
    other 20 and climbs as the uninterrupted run did."""
    problem = Problem(model, 0, 0, 20.0)
    opts = make_options("rl", **extra)
    straight = run_planner("rl", problem, np.random.default_rng(3), make_options("rl", episodes=200, **extra))
    ck = tmp_path / "run.pt"
    calls = []

    def stop_at_100():  # polled once per round of 10 episodes
        calls.append(1)
        return len(calls) == 10

    half = run_planner("rl", problem, np.random.default_rng(3),
                       make_options("rl", episodes=200, checkpoint=str(ck), stop=stop_at_100, **extra))
    assert half.episodes == 100 and half.extra["interrupted"] and ck.is_file()
    blob = load_checkpoint(ck)
    assert {"qnet", "target", "optim", "replay", "rng"} <= set(blob) and blob["counters"]["episodes"] == 100
    # no --episodes: the interrupted run's N (200) is kept; the RNG state comes from the checkpoint
    ck2 = tmp_path / "resumed.pt"
    resumed = run_planner("rl", problem, np.random.default_rng(999), make_options("rl", resume=str(ck), checkpoint=str(ck2)))
    assert resumed.episodes == straight.episodes == 200 - round(200 * opts.polish_share)
    assert resumed.path == straight.path and resumed.mi == straight.mi and resumed.effort == straight.effort == 200
    assert resumed.extra.get("polish") == straight.extra.get("polish") and ("polish" in straight.extra) == (opts.polish_share > 0)
    assert straight.extra["go_explore"] == (opts.go_explore > 0 and opts.go_explore_min_steps <= 8)  # 20 m: 8 steps
    assert [r["avg_reward"] for r in resumed.extra["curve"]] == [r["avg_reward"] for r in straight.extra["curve"]]
    assert resumed.extra["updates"] == straight.extra["updates"]
    # the seed the run began with, not the resuming generator's (999); both checkpoints hold it
    assert straight.extra["seed"] == resumed.extra["seed"] == blob["seed"] == load_checkpoint(ck2)["seed"] == 3
    assert len(blob["archive"]) > 0 if extra.get("go_explore") else blob["archive"] == []  # the defaults: none (from elites)
    assert len(blob["elites"]) > 1 if opts.imitate_elites > 1 else blob["elites"] is None
    for a, b in zip(load_checkpoint(ck2)["qnet"].values(), straight_params(problem, tmp_path, extra), strict=True):
        assert torch.equal(a, b)


def straight_params(problem, tmp_path, extra):
    ck = tmp_path / "straight.pt"
    run_planner("rl", problem, np.random.default_rng(3), make_options("rl", episodes=200, checkpoint=str(ck), **extra))
    return list(load_checkpoint(ck)["qnet"].values())


def test_stop_flag_checkpoints_and_returns_early(model, tmp_path):
    ck = tmp_path / "stop.pt"
    calls = []

    def stop():
        calls.append(1)
        return len(calls) >= 3

    res = run_planner("rl", Problem(model, 0, 0, 20.0), np.random.default_rng(0),
                      make_options("rl", episodes=1000, checkpoint=str(ck), stop=stop))
    assert res.extra["interrupted"] and res.episodes == 30
    assert load_checkpoint(ck)["counters"]["episodes"] == 30


def test_a_resumed_run_keeps_the_options_it_began_with(model, tmp_path):
    """Resuming takes the run's options from its checkpoint, not today's defaults: a run begun with
    eps_end=0.5 continues at 0.5 under a default of 0.2, and ends as the uninterrupted run does."""
    problem = Problem(model, 0, 0, 20.0)
    straight = run_planner("rl", problem, np.random.default_rng(5), make_options("rl", episodes=200, eps_end=0.5))
    ck = tmp_path / "run.pt"
    calls = []
    run_planner("rl", problem, np.random.default_rng(5), make_options(
        "rl", episodes=200, eps_end=0.5, checkpoint=str(ck), stop=lambda: calls.append(1) or len(calls) == 10))
    resumed = run_planner("rl", problem, np.random.default_rng(0), make_options("rl", resume=str(ck)))
    assert make_options("rl").eps_end != 0.5
    assert resumed.extra["curve"][-1]["epsilon"] == pytest.approx(0.5)
    assert resumed.path == straight.path and resumed.mi == straight.mi
    assert [r["epsilon"] for r in resumed.extra["curve"]] == [r["epsilon"] for r in straight.extra["curve"]]


def test_resume_refuses_other_problems_and_bad_files(model, area_two, tmp_path):
    ck = tmp_path / "a.pt"
    run_planner("rl", Problem(model, 0, 0, 20.0), np.random.default_rng(0), make_options("rl", episodes=20, checkpoint=str(ck)))
    with pytest.raises(UserError, match="resume it with those"):
        run_planner("rl", Problem(model, 0, 0, 25.0), np.random.default_rng(0), make_options("rl", episodes=40, resume=str(ck)))
    other = RewardModel.for_world(area_two, "paper")
    with pytest.raises(UserError, match="belongs to world area_one"):
        run_planner("rl", Problem(other, 0, 0, 20.0), np.random.default_rng(0), make_options("rl", episodes=40, resume=str(ck)))
    bad = tmp_path / "bad.pt"
    bad.write_bytes(ck.read_bytes()[:100])
    with pytest.raises(UserError, match="not readable"):
        load_checkpoint(bad)
    with pytest.raises(UserError, match="does not exist"):
        load_checkpoint(tmp_path / "none.pt")


def test_naive_ablation_is_registered(model):
    res = run_planner("rl-naive", Problem(model, 0, 0, 20.0), np.random.default_rng(0), make_options("rl-naive", episodes=100))
    assert res.extra["exploration"] == "naive"
    assert res.path[0] == 0 and res.path[-1] == 0


def test_cuda_request_without_gpu_is_a_user_error(model):
    if torch.cuda.is_available():
        pytest.skip("a GPU is present")
    with pytest.raises(UserError, match="no CUDA GPU"):
        run_planner("rl", Problem(model, 0, 0, 20.0), np.random.default_rng(0), make_options("rl", episodes=10, device="cuda"))


@pytest.mark.parametrize("name, message", [("mps", "runs on cpu or cuda, not mps"), ("meta", "not meta"),
                                           ("xla", "not xla"), ("gpu", "unknown torch device 'gpu'")])
def test_a_device_torch_knows_but_robot_ipp_does_not_run_on_is_one_line(name, message):
    from robot_ipp.planners.rl import resolve_device

    with pytest.raises(UserError, match=message):
        resolve_device(name)
    assert resolve_device("cpu") == torch.device("cpu")


def test_a_cuda_index_beyond_the_gpus_is_one_line(monkeypatch):
    from robot_ipp.planners.rl import resolve_device

    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 1)
    assert resolve_device("cuda:0") == torch.device("cuda:0")
    with pytest.raises(UserError, match=r"--device cuda:5: torch sees 1 CUDA GPU\(s\) here \(cuda:0 to cuda:0\)"):
        resolve_device("cuda:5")


def test_per_episode_exploration_rates():
    """eps_spread = 1: every episode of a round at the schedule's rate; otherwise geometric from it
    down to rate / eps_spread; below 1 is refused in one line."""
    from robot_ipp.planners.rl import episode_epsilons

    assert np.array_equal(episode_epsilons(make_options("rl"), 0.3), np.full(10, 0.3))
    rates = episode_epsilons(make_options("rl", eps_spread=8.0, envs=4), 0.4)
    assert np.allclose(rates, [0.4, 0.2, 0.1, 0.05])
    assert np.array_equal(episode_epsilons(make_options("rl", envs=1, eps_spread=8.0), 0.5), [0.5])


def test_eps_spread_below_one_is_refused(model):
    with pytest.raises(UserError, match="eps_spread must be >= 1"):
        run_planner("rl", Problem(model, 0, 0, 20.0), np.random.default_rng(0), make_options("rl", episodes=10, eps_spread=0.5))


def test_per_episode_value_noise():
    """q_noise = 0 draws nothing (runs plan exactly as before it existed); otherwise one N(0, q_noise^2)
    draw per episode and vertex."""
    from robot_ipp.planners.rl import episode_noise

    rng = np.random.default_rng(3)
    off = episode_noise(make_options("rl"), 4, 30, rng)
    assert off.shape == (4, 1) and not off.any()
    assert rng.random() == np.random.default_rng(3).random()
    on = episode_noise(make_options("rl", q_noise=0.5), 4, 5000, np.random.default_rng(3))
    assert on.shape == (4, 5000) and on.dtype == np.float32
    assert np.allclose(on.std(axis=1), 0.5, rtol=0.05) and np.allclose(on.mean(axis=1), 0.0, atol=0.03)
    assert not np.allclose(on[0], on[1])


def test_annealed_value_noise_falls_linearly_to_zero():
    """q_noise_decay: the noise's std is q_noise at episode 0, half of it half-way, 0 at the end;
    without it the std stays q_noise. The draws of a round follow the scale of its first episode."""
    from robot_ipp.planners.rl import episode_noise, noise_scale

    flat = make_options("rl", episodes=1000, q_noise=0.4)
    decay = make_options("rl", episodes=1000, q_noise=0.4, q_noise_decay=True)
    assert [noise_scale(flat, e) for e in (0, 500, 1000)] == [0.4, 0.4, 0.4]
    assert np.allclose([noise_scale(decay, e) for e in (0, 250, 500, 1000)], [0.4, 0.3, 0.2, 0.0])
    late = episode_noise(decay, 4, 5000, np.random.default_rng(3), episode=750)
    assert np.allclose(late.std(axis=1), 0.1, rtol=0.05)
    assert np.array_equal(episode_noise(flat, 4, 50, np.random.default_rng(3), episode=750),
                          episode_noise(flat, 4, 50, np.random.default_rng(3)))


def test_each_round_draws_its_noise_at_its_own_episode(model, monkeypatch):
    """The training loop asks for each round's noise at the episode the round starts at, which is
    what lets q_noise_decay anneal it."""
    from robot_ipp.planners import rl

    asked = []

    def spy(opts, k, n, rng, episode=0):
        asked.append((k, episode))
        return real(opts, k, n, rng, episode)

    real = rl.episode_noise
    monkeypatch.setattr(rl, "episode_noise", spy)
    run_planner("rl", Problem(model, 0, 0, 20.0), np.random.default_rng(0),
                v1_options(episodes=25, envs=10, q_noise=0.5, q_noise_decay=True, learning_starts=10**6))
    assert asked == [(10, 0), (10, 10), (5, 20)]


def test_value_noise_reaches_the_greedy_steps(model):
    """Without exploration or learning, a round's episodes are the same greedy walk; with value noise
    each follows its own perturbed Q-values, so their returns (one epoch per episode) differ."""
    kw = dict(episodes=10, envs=10, epoch_episodes=1, eps_start=0.0, eps_end=0.0, learning_starts=10**6,
              greedy_every=10**6, imitate_every=0)
    returns = {}
    for q_noise in (0.0, 1.0):
        res = run_planner("rl", Problem(model, 0, 0, 20.0), np.random.default_rng(0), v1_options(q_noise=q_noise, **kw))
        returns[q_noise] = [e["avg_reward"] for e in res.extra["curve"]]
    assert len(returns[0.0]) == 10 and len(set(returns[0.0])) == 1
    assert len(set(returns[1.0])) > 3


def test_negative_q_noise_is_refused(model):
    with pytest.raises(UserError, match="q_noise must be >= 0"):
        run_planner("rl", Problem(model, 0, 0, 20.0), np.random.default_rng(0), make_options("rl", episodes=10, q_noise=-0.1))


def test_go_explore_archive_keeps_each_cells_best_partial_walk(model):
    """A cell is (v_k, floor(cells * spent / B)); a walk replaces the cell's only when its MI is higher.
    Off or empty, no episode returns anywhere and the RNG is untouched."""
    from robot_ipp.planners.rl import archive_offer, archive_returns

    env = IPPEnv(model, 0, 26, 25.0)
    env.reset()
    archive: dict = {}
    for a in (1, 3):
        env.step(a)
    cost = model.world.check_path([0, 1, 3])
    key = (3, int(10 * cost / 25.0))
    archive_offer(archive, env, 5.0, 10)
    archive_offer(archive, env, 4.0, 10)
    assert archive == {key: (5.0, [0, 1, 3])}
    archive_offer(archive, env, 6.0, 10)
    assert archive[key][0] == 6.0
    rng = np.random.default_rng(3)
    assert archive_returns(None, 10, 3, rng) == [None] * 10 and archive_returns([], 10, 3, rng) == [None] * 10
    assert rng.random() == np.random.default_rng(3).random()
    goals = archive_returns([[0, 1, 3]], 10, 3, rng)
    assert goals[:7] == [None] * 7 and goals[7:] == [[0, 1, 3]] * 3
    assert archive_returns([[0, 1, 3]], 2, 3, rng) == [[0, 1, 3]] * 2  # a short last round
    draws = archive_returns([[0, 1], [0, 2], [0, 1, 3]], 600, 600, rng)  # uniform over the walks
    assert sorted(np.unique([len(g) * 10 + g[1] for g in draws], return_counts=True)[1]) == pytest.approx([200] * 3, abs=40)


def test_go_explore_episodes_replay_an_archived_walk_first(model, monkeypatch, tmp_path):
    """The last go_explore episodes of a round begin with the walk of the cell drawn for them; every
    archived walk is a valid partial walk of its cell whose MI is the model's closed form."""
    from robot_ipp.planners import rl

    drawn, episodes = [], {}
    real_returns, real_reset, real_step = rl.archive_returns, IPPEnv.reset, IPPEnv.step

    def spy_returns(walks, k, n, rng):
        goals = real_returns(walks, k, n, rng)
        drawn.append(goals)
        return goals

    def spy_reset(self, **kw):
        episodes.setdefault(id(self), []).append([self.start])
        return real_reset(self, **kw)

    def spy_step(self, a):
        episodes[id(self)][-1].append(int(a))
        return real_step(self, a)

    monkeypatch.setattr(rl, "archive_returns", spy_returns)
    monkeypatch.setattr(IPPEnv, "reset", spy_reset)
    monkeypatch.setattr(IPPEnv, "step", spy_step)
    ck = tmp_path / "ge.pt"
    problem = Problem(model, 0, 26, 25.0)
    run_planner("rl", problem, np.random.default_rng(0), v1_options(
        episodes=100, envs=10, go_explore=4, greedy_every=10**6, imitate_every=0, checkpoint=str(ck)))
    runs = [e for e in episodes.values() if len(e) == 10]  # the 10 training envs (the probe never resets)
    assert len(runs) == 10 and len(drawn) == 10
    assert drawn[0] == [None] * 10  # the archive is empty before the first round
    returned = 0
    for r, goals in enumerate(drawn[1:], start=1):
        assert goals[:6] == [None] * 6
        for i in range(6, 10):
            assert runs[i][r][:len(goals[i])] == goals[i]
            returned += len(goals[i]) > 1
    assert returned == 9 * 4  # every round after the first: 4 returns, each to a walk past v_s
    archive = load_checkpoint(ck)["archive"]
    assert len(archive) > 20
    w = model.world
    for v, b, f, walk in archive:
        cost = w.check_path(walk)
        assert walk[0] == 0 and walk[-1] == v and 26 not in walk
        assert b == int(10 * cost / 25.0) and cost + w.shortest[v, 26] <= 25.0 + 1e-9
        assert f == pytest.approx(model.f_direct(walk), rel=1e-9)


def test_go_explore_from_best_returns_to_prefixes_of_the_incumbent(model, monkeypatch):
    """With go_explore_from="best" the cells offered each round are the best walk's prefixes of
    2 to len - 1 vertices, the best walk being a valid walk v_s -> v_t of the run so far."""
    from robot_ipp.planners import rl

    assert rl.incumbent_prefixes(None) == [] and rl.incumbent_prefixes([0, 1]) == []
    assert rl.incumbent_prefixes([0, 1, 3, 1, 0]) == [[0, 1], [0, 1, 3], [0, 1, 3, 1]]
    offered = []
    real = rl.archive_returns

    def spy(walks, k, n, rng):
        offered.append(walks)
        return real(walks, k, n, rng)

    monkeypatch.setattr(rl, "archive_returns", spy)
    res = run_planner("rl", Problem(model, 0, 26, 30.0), np.random.default_rng(0),
                      v1_options(episodes=100, envs=10, go_explore=2, go_explore_from="best"))
    assert offered[0] == []  # no valid walk before the first round
    w, f = model.world, []
    for walks in offered[1:]:
        best = walks[-1] + [26]  # the longest prefix lacks only v_t
        assert w.check_path(best) <= 30.0 + 1e-9 and best.count(26) == 1
        assert walks == [best[:j] for j in range(2, len(best))]
        f.append(model.f_direct(best))
    assert all(a <= b + 1e-9 for a, b in zip(f, f[1:] + [res.mi]))  # the best walk so far: never worse
    assert len(set(np.round(f, 9))) > 1  # and it improved during the run (so the check above has teeth)


def test_go_explore_from_elites_returns_to_prefixes_of_the_runner_up_basins(model, monkeypatch):
    """With go_explore_from="elites" the walks offered each round are the prefixes of the kept
    basins' walks other than the best one (none while there is only the incumbent's basin), and
    the returning episodes replay one of them."""
    from robot_ipp.planners import rl

    el = rl.Elites(size=3, distance=0.5)
    assert rl.elite_prefixes(None, None) == [] and rl.elite_prefixes(el, None) == []
    best, other, third = [0, 1, 3, 1, 0], [0, 5, 6, 0], [0, 8, 9, 8, 0]
    for f, p in ((3.0, best), (2.0, other), (1.0, third)):
        el.offer(f, p)
    assert rl.elite_prefixes(el, best) == [[0, 5], [0, 5, 6], [0, 8], [0, 8, 9], [0, 8, 9, 8]]
    offered, snapshots, goals = [], [], []
    real_returns, real_prefixes = rl.archive_returns, rl.elite_prefixes

    def spy_prefixes(elites, best):
        snapshots.append(([list(p) for _, p in elites.walks], list(best) if best else None))
        return real_prefixes(elites, best)

    def spy_returns(walks, k, n, rng):
        offered.append(walks)
        goals.append(real_returns(walks, k, n, rng))
        return goals[-1]

    monkeypatch.setattr(rl, "elite_prefixes", spy_prefixes)
    monkeypatch.setattr(rl, "archive_returns", spy_returns)
    run_planner("rl", Problem(model, 0, 26, 30.0), np.random.default_rng(0),
                v1_options(episodes=200, envs=10, imitate_elites=3, go_explore=2, go_explore_from="elites"))
    assert len(snapshots) == len(offered) == 20
    for (walks, best), prefixes, drawn in zip(snapshots, offered, goals):
        others = [p for p in walks if p != best]
        assert prefixes == [p[:j] for p in others for j in range(2, len(p))]
        assert all(g in prefixes for g in drawn if g is not None)
        assert sum(g is not None for g in drawn) == (2 if prefixes else 0)
    assert sum(bool(p) for p in offered) >= 10  # runner-up basins were returned to in half the rounds or more


@pytest.mark.parametrize("learn", [True, False])
def test_go_explore_learn_return_false_keeps_the_replayed_steps_out_of_the_replay(model, monkeypatch, learn):
    """Every step of every training episode is one transition in the replay, except, with
    go_explore_learn_return=False, the steps a returning episode replays (len(goal) - 1 each)."""
    from robot_ipp.planners import replay, rl

    rounds, stored, steps = [], [0], [0]
    real_returns, real_add, real_step = rl.archive_returns, replay.PrioritizedReplay.add, IPPEnv.step

    def spy_returns(archive, k, n, rng):
        rounds.append(real_returns(archive, k, n, rng))
        return rounds[-1]

    def spy_add(self, *a, **kw):
        stored[0] += 1
        return real_add(self, *a, **kw)

    def spy_step(self, a):
        steps[0] += 1
        return real_step(self, a)

    monkeypatch.setattr(rl, "archive_returns", spy_returns)
    monkeypatch.setattr(replay.PrioritizedReplay, "add", spy_add)
    monkeypatch.setattr(IPPEnv, "step", spy_step)
    run_planner("rl", Problem(model, 0, 26, 25.0), np.random.default_rng(0), v1_options(
        episodes=100, envs=10, go_explore=4, go_explore_learn_return=learn, greedy_every=10**6, imitate_every=0))
    replayed = sum(len(g) - 1 for goals in rounds for g in goals if g is not None)
    assert replayed > 9 * 4  # every round after the first returns 4 episodes past v_s
    assert stored[0] == steps[0] - (0 if learn else replayed)


@pytest.mark.parametrize("window, returns", [({"go_explore_end": 0.5}, [True] * 5 + [False] * 5),
                                             ({"go_explore_start": 0.3}, [False] * 3 + [True] * 7),
                                             ({"go_explore_start": 0.3, "go_explore_end": 0.8}, [False] * 3 + [True] * 5 + [False] * 2)])
def test_go_explore_returns_only_between_go_explore_start_and_end(model, monkeypatch, window, returns):
    """Rounds outside [go_explore_start, go_explore_end) of the run draw no cells (the archive is
    offered as None); those inside do."""
    from robot_ipp.planners import rl

    offered = []
    real = rl.archive_returns

    def spy(archive, k, n, rng):
        offered.append(archive is not None)
        return real(archive, k, n, rng)

    monkeypatch.setattr(rl, "archive_returns", spy)
    run_planner("rl", Problem(model, 0, 26, 25.0), np.random.default_rng(0),
                v1_options(episodes=100, envs=10, go_explore=2, **window))
    assert offered == returns


@pytest.mark.parametrize("bad, message", [
    ({"go_explore": -1}, r"go_explore \(--go-explore\) must be an integer >= 0"), ({"go_explore": 2.0}, r"go_explore \(--go-explore\) must be an integer >= 0"),
    ({"archive_cells": 0}, "archive_cells must be an integer >= 1"),
    ({"archive_cells": 2.5}, "archive_cells must be an integer >= 1"),
    ({"go_explore": 2, "go_explore_end": 1.5}, "go_explore_end must be in"),
    ({"go_explore": 2, "go_explore_end": -0.1}, "go_explore_end must be in"),
    ({"go_explore": 2, "go_explore_end": float("nan")}, "go_explore_end must be in"),
    ({"go_explore": 2, "go_explore_start": -0.1}, "go_explore_start must be in"),
    ({"go_explore": 2, "go_explore_start": 0.6, "go_explore_end": 0.5}, "go_explore_start must be in"),
    ({"go_explore": 2, "go_explore_start": float("nan")}, "go_explore_start must be in"),
    ({"go_explore": 2, "go_explore_from": "cells"}, "go_explore_from must be 'archive', 'best' or 'elites'"),
    ({"go_explore": 2, "go_explore_min_steps": -1.0}, "go_explore_min_steps must be >= 0"),
    ({"go_explore": 2, "go_explore_min_steps": float("nan")}, "go_explore_min_steps must be >= 0")])
def test_go_explore_options_are_checked(model, bad, message):
    """(go_explore_from="elites" with imitate_elites=1 is no error: see the next test.)"""
    with pytest.raises(UserError, match=message):
        run_planner("rl", Problem(model, 0, 0, 20.0), np.random.default_rng(0), v1_options(episodes=10, **bad))


def test_returns_to_the_runner_up_basins_with_one_basin_kept_plan_as_without_go_explore(model):
    """imitate_elites=1 keeps no runner-up basin, so go_explore_from="elites" has nothing to return to:
    the run is exactly the run without Go-Explore (no extra draws); with 3 basins it is not."""
    def plan(**kw):
        res = run_planner("rl", Problem(model, 0, 26, 30.0), np.random.default_rng(2), v1_options(episodes=100, **kw))
        return res.path, res.mi, [c["avg_reward"] for c in res.extra["curve"]]

    assert plan(go_explore=2, go_explore_from="elites") == plan()
    from robot_ipp.planners.rl import go_explore_applies

    problem = Problem(model, 0, 26, 30.0)
    assert not go_explore_applies(problem, RLOptions(**{**RLOptions.V1, "go_explore": 2, "go_explore_from": "elites"}))
    assert go_explore_applies(problem, RLOptions(**{**RLOptions.V1, "go_explore": 2, "go_explore_from": "elites",
                                                    "imitate_elites": 3}))
    assert plan(go_explore=2, go_explore_from="elites", imitate_elites=3) != plan(imitate_elites=3)


def test_go_explore_min_steps_keeps_go_explore_to_long_walks(model, area_two):
    """walk_steps is B over the mean edge length (area_one's edges are all 2.5 m; area_two's mean,
    computed here from its edges, is not); below go_explore_min_steps a Go-Explore run plans exactly
    as a run without it, at or above the threshold exactly as one without the threshold."""
    from robot_ipp.planners.rl import walk_steps

    assert walk_steps(Problem(model, 0, 26, 40.0)) == pytest.approx(16.0)
    two = RewardModel.for_world(area_two, "paper")
    lengths = [area_two.edge_length[(u, v)] for u in range(area_two.n_vertices) for v in area_two.neighbours[u]]
    assert walk_steps(Problem(two, 0, 0, 120.0)) == pytest.approx(120.0 / np.mean(lengths))
    assert 30 < walk_steps(Problem(two, 0, 0, 100.0)) < walk_steps(Problem(two, 0, 0, 140.0)) < 50

    def plan(**kw):
        res = run_planner("rl", Problem(model, 0, 26, 25.0), np.random.default_rng(0),
                          v1_options(episodes=100, envs=10, **kw))
        return res.path, res.mi, [c["avg_reward"] for c in res.extra["curve"]], res.extra["go_explore"]

    off, on = plan(), plan(go_explore=4)
    assert off[:3] != on[:3] and not off[3] and on[3]  # Go-Explore changes this run (so the checks below have teeth)
    assert plan(go_explore=4, go_explore_min_steps=10.01) == off[:3] + (False,)  # 25 m / 2.5 m = 10 steps < 10.01
    assert plan(go_explore=4, go_explore_min_steps=10.0) == on


def test_n_step_windows():
    from robot_ipp.planners.replay import PrioritizedReplay
    from robot_ipp.planners.rl import store_n_step

    buf = PrioritizedReplay(16, 8)
    opts = RLOptions(n_step=3, gamma=0.5)
    pending = []
    path = [0]
    for a, r in ((1, 1.0), (3, 2.0), (4, 4.0)):
        path.append(a)
        pending.append((len(path) - 1, a, r))
        store_n_step(buf, pending, path, False, opts)
    # the first window closed after three steps: R = 1 + 0.5*2 + 0.25*4, bootstrap at |s''| = 4
    assert len(buf) == 1 and buf.reward[0] == 3.0 and buf.s_len[0] == 1 and buf.boot[0] == 4
    assert buf.seq[0, :4].tolist() == [0, 1, 3, 4] and not buf.done[0]
    path.append(7)
    pending.append((4, 7, 8.0))
    store_n_step(buf, pending, path, True, opts)  # episode over: every open window is flushed
    assert len(buf) == 4 and pending == []
    assert buf.reward[1:4].tolist() == [2.0 + 0.5 * 4 + 0.25 * 8, 4.0 + 0.5 * 8, 8.0]
    assert buf.done[1:4].all() and buf.s_len[1:4].tolist() == [2, 3, 4]


# ------------------------------------------------------------------------- fine-tuning (issue 6)


@pytest.fixture(scope="module")
def base_checkpoint(model, tmp_path_factory):
    """A base run on <0, 0, 25> whose network later runs fine-tune from."""
    ck = tmp_path_factory.mktemp("base") / "base.pt"
    run_planner("rl", Problem(model, 0, 0, 25.0), np.random.default_rng(0), make_options("rl", episodes=600, checkpoint=str(ck)))
    return ck


def test_fine_tuning_keeps_the_new_problem_buffers_and_valid_replay(model, base_checkpoint):
    from robot_ipp.planners.rl import checkpoint_replay, init_state, valid_transitions

    problem = Problem(model, 0, 26, 22.0)
    opts = make_options("rl", episodes=10, init_from=str(base_checkpoint), init_replay=True)
    st, opts2 = init_state(problem, opts, np.random.default_rng(0), torch.device("cpu"), 40)
    blob = load_checkpoint(base_checkpoint)
    assert torch.equal(st.qnet.head.weight, blob["qnet"]["head.weight"])  # learned parameters copied
    assert torch.allclose(st.qnet.to_end, torch.tensor(model.world.shortest[:, 26], dtype=torch.float32))  # not the base's
    assert st.qnet.budget == 22.0 and opts2.budget_input == blob["network"]["budget_input"]
    base_rep = checkpoint_replay(blob)
    # of a tour's replay, a 0 -> 26 run can use only the steps that keep 26 within reach of 22 m and
    # never end an episode (the tour's episodes ended at 0, not at 26)
    assert 0 <= len(st.replay) < len(base_rep) and not st.replay.done[: len(st.replay)].any()
    assert valid_transitions(st.replay, problem).all()
    tour = Problem(model, 0, 0, 22.0)
    kept = valid_transitions(base_rep, tour)
    assert 0 < kept.sum() < len(base_rep)  # budget 22 < 25 drops the walks that no longer fit
    for i in np.flatnonzero(kept)[:200]:
        seq = base_rep.seq[i, : base_rep.boot[i]].tolist()
        assert model.world.check_path(seq) + model.world.shortest[seq[-1], 0] <= 22.0 + 1e-9


def test_init_from_refuses_other_worlds_and_shapes(model, base_checkpoint, tmp_path):
    blob = load_checkpoint(base_checkpoint)
    other = dict(blob, world={**blob["world"], "name": "area_two", "fingerprint": "0" * 16})
    torch.save(other, tmp_path / "other.pt")
    problem = Problem(model, 0, 0, 22.0)
    with pytest.raises(UserError, match="belongs to world area_two"):
        run_planner("rl", problem, np.random.default_rng(0), make_options("rl", episodes=10, init_from=str(tmp_path / "other.pt")))
    bigger = dict(blob, network={**blob["network"], "hidden": 2 * blob["network"]["hidden"]})
    torch.save(bigger, tmp_path / "shape.pt")
    with pytest.raises(UserError, match="another network shape"):
        run_planner("rl", problem, np.random.default_rng(0), make_options("rl", episodes=10, init_from=str(tmp_path / "shape.pt")))
    with pytest.raises(UserError, match="give one"):
        run_planner("rl", problem, np.random.default_rng(0),
                    make_options("rl", episodes=10, init_from=str(base_checkpoint), resume=str(base_checkpoint)))


def test_fine_tuning_starts_above_random_init_on_a_nearby_budget(model, base_checkpoint):
    """The base network (<0, 0, 25>) fine-tuned to <0, 0, 27>: its first epoch's average reward is
    well above a random network's, at the default schedule and at fine-tuning's own epsilon."""
    problem = Problem(model, 0, 0, 27.0)

    def first_epoch(**kw):
        res = run_planner("rl", problem, np.random.default_rng(0), make_options("rl", episodes=100, **kw))
        return res.extra["curve"][0]

    tuned = first_epoch(init_from=str(base_checkpoint))
    random, random_low_eps = first_epoch(), first_epoch(eps_start=0.3)
    assert tuned["avg_reward"] > max(random["avg_reward"], random_low_eps["avg_reward"]) + 2.0
    assert tuned["best_mi"] >= random["best_mi"]


def test_self_imitation_stores_the_walk_as_an_episode_would(model):
    """store_walk: 1-step rewards along a walk add up to f(P) - f([v_s]) (the model's closed form);
    n-step windows are sums of n of them, the last ones flagged done."""
    from robot_ipp.planners.replay import PrioritizedReplay
    from robot_ipp.planners.rl import store_walk, walk_rewards

    problem = Problem(model, 0, 26, 25.0)
    walk = run_planner("brute", problem, np.random.default_rng(0)).path
    env = IPPEnv(model, 0, 26, 25.0)
    rewards = walk_rewards(env, walk)
    assert sum(rewards) == pytest.approx(model.f_direct(walk) - model.f_direct([0]), rel=1e-9)
    buf = PrioritizedReplay(64, len(walk))
    store_walk(buf, walk, rewards, RLOptions(n_step=3), 26, 25.0)
    m = len(walk) - 1
    assert len(buf) == m and buf.s_len[:m].tolist() == list(range(1, m + 1))
    assert buf.action[:m].tolist() == walk[1:]
    assert np.allclose(buf.reward[:m], [sum(rewards[i:i + 3]) for i in range(m)])
    assert buf.done[:m].tolist() == [i + 3 >= m for i in range(m)]
    assert (buf.end[:m] == 26).all() and buf.seq[m - 1, :m + 1].tolist() == walk


def last_transition_copies(blob: dict, path: list[int]) -> int:
    """How many times a checkpoint's replay holds the last (done) transition of ``path``."""
    rep = blob["replay"]
    seq, s_len, done = rep["seq"].numpy(), rep["s_len"].numpy(), rep["done"].numpy()
    m = len(path)
    last = (s_len == m - 1) & done & (seq[:, :m] == np.array(path)).all(axis=1)
    return int(last[: int(rep["count"])].sum())


def test_self_imitation_replays_the_best_walk(model, tmp_path):
    """With imitate_every the final replay holds the best walk's last transition many times (once per
    re-insertion); the paper's loop (imitate_every=0) holds it at most once (the episode that found it)."""
    def copies(imitate_every):
        ck = tmp_path / f"im{imitate_every}.pt"
        res = run_planner("rl", Problem(model, 0, 26, 25.0), np.random.default_rng(1),
                          v1_options(episodes=200, imitate_every=imitate_every, checkpoint=str(ck)))
        return last_transition_copies(load_checkpoint(ck), res.path)

    assert copies(0) <= 1
    assert copies(10) >= 10


def test_polish_climbs_from_the_runs_answer_and_leaves_training_as_it_was(model):
    """polish=k trains exactly as polish=0 (same curve, same pre-polish answer) and then returns
    hill_climb of that answer with a generator spawned from the run's at the start, so its answer
    is never below the unpolished one and can be recomputed from it."""
    from robot_ipp.planners.local_search import hill_climb

    problem = Problem(model, 0, 26, 30.0)
    plain = run_planner("rl", problem, np.random.default_rng(4), v1_options(episodes=60))
    polished = run_planner("rl", problem, np.random.default_rng(4), v1_options(episodes=60, polish=300))
    assert polished.extra["curve"] == [{**c, "wall_s": p["wall_s"]} for c, p in zip(plain.extra["curve"], polished.extra["curve"])]
    assert polished.extra["polish"]["mi_before"] == plain.mi and polished.mi >= plain.mi
    again = hill_climb(problem, plain.path, np.random.default_rng(4).spawn(1)[0], 300)
    assert (polished.path, polished.mi) == (again.path, again.mi) and polished.extra["polish"]["steps"] == again.steps
    assert polished.mi > plain.mi  # 60 episodes leave room: the climb did something (so the checks have teeth)
    assert polished.cost == model.world.check_path(polished.path)
    with pytest.raises(UserError, match=r"polish \(--polish\) must be an integer >= 0"):
        run_planner("rl", problem, np.random.default_rng(0), v1_options(episodes=10, polish=-1))


def test_polish_share_takes_the_trials_from_the_episodes(model, tmp_path):
    """polish_share=s of E episodes is the run of E - round(sE) episodes with polish=round(sE):
    the same answer and curve; its effort (bench paper's cell) is E walks, where polish comes on
    top; a run stopped and resumed goes on as it began; bad shares get one line."""
    from robot_ipp.bench.paper import run_cell

    problem = Problem(model, 0, 26, 30.0)
    shared = run_planner("rl", problem, np.random.default_rng(4), v1_options(episodes=100, polish_share=0.4))
    plain = run_planner("rl", problem, np.random.default_rng(4), v1_options(episodes=60, polish=40))
    assert (shared.path, shared.mi, shared.episodes) == (plain.path, plain.mi, 60)
    assert [c["avg_reward"] for c in shared.extra["curve"]] == [c["avg_reward"] for c in plain.extra["curve"]]
    assert shared.extra["polish"]["trials"] == 40 and shared.extra["polish"]["mi_before"] < shared.mi  # it climbed
    cell = {"world": "area_one", "start": 0, "end": 26, "budget": 30.0, "planner": "rl", "seed": 4}
    assert run_cell({**cell, "options": {**RLOptions.V1, "episodes": 20, "polish_share": 0.5}})["effort"] == 20
    row = run_cell({**cell, "options": {**RLOptions.V1, "episodes": 20, "polish": 10}})
    assert row["effort"] == 30 and row["polish"]["trials"] == 10 and row["polish"]["won"] == 0  # the cell keeps the climb
    assert row["polish"]["starts"] == [[pytest.approx(row["polish"]["mi_before"], rel=1e-12), row["mi"]]]  # one climb

    ck, calls = tmp_path / "run.pt", []
    half = run_planner("rl", problem, np.random.default_rng(4), v1_options(
        episodes=100, polish_share=0.4, checkpoint=str(ck), stop=lambda: calls.append(1) or len(calls) == 3))
    assert half.episodes == 30 and half.extra["interrupted"] and len(calls) == 3  # stopped in training: no climb
    assert "polish" not in half.extra and half.effort == 30
    resumed = run_planner("rl", problem, np.random.default_rng(999), make_options("rl", resume=str(ck)))
    assert (resumed.path, resumed.mi, resumed.episodes) == (shared.path, shared.mi, 60)

    for bad, match in (({"polish_share": 1.0}, r"polish_share \(--polish-share\) must be in \[0, 1\)"),
                       ({"polish_share": -0.1}, r"polish_share \(--polish-share\) must be in \[0, 1\)"),
                       ({"polish_share": 0.3, "polish": 10}, "not both.*set it to 0")):
        with pytest.raises(UserError, match=match):
            run_planner("rl", problem, np.random.default_rng(0), v1_options(episodes=10, **bad))
    # a share that rounds to no trial only trains; one that would take every episode leaves one to train
    few = run_planner("rl", problem, np.random.default_rng(0), v1_options(episodes=10, polish_share=0.01))
    assert (few.episodes, few.effort) == (10, 10) and "polish" not in few.extra
    most = run_planner("rl", problem, np.random.default_rng(0), v1_options(episodes=10, polish_share=0.99))
    assert (most.episodes, most.effort, most.extra["polish"]["trials"]) == (1, 10, 9)


def test_a_climb_reports_progress_and_stops_between_trials_and_resumes_as_it_began(model, tmp_path):
    """The climb of polish_share=0.4 (100 episodes: 60 trained, 40 trials) carries the progress bar
    on from the 60 episodes to the whole effort of 100; a stop asked for during the climb ends it
    at the next trial with the trained answer and no claimed climb, and the run resumed from its
    checkpoint climbs as the uninterrupted run did. climb_each's stop: the climbs begun, the last
    cut short, each what hill_climb gives for the trials it ran."""
    from robot_ipp.planners.local_search import hill_climb
    from robot_ipp.planners.rl import climb_each

    problem = Problem(model, 0, 26, 30.0)
    reports = []
    whole = run_planner("rl", problem, np.random.default_rng(4), v1_options(episodes=100, polish_share=0.4),
                        lambda done, total, stats: reports.append((done, total)))
    assert reports[0] == (10, 60) and reports[-1] == (100, 100) and (60, 100) in reports
    assert all(a[0] <= b[0] for a, b in zip(reports, reports[1:])) and whole.extra["polish"]["trials"] == 40
    trained = run_planner("rl", problem, np.random.default_rng(4), v1_options(episodes=60))
    assert whole.extra["polish"]["mi_before"] == trained.mi < whole.mi  # it climbed, so a cut climb would show

    ck, calls = tmp_path / "climb.pt", []  # training asks once a round (6 rounds), the climb before each trial
    cut = run_planner("rl", problem, np.random.default_rng(4), v1_options(
        episodes=100, polish_share=0.4, checkpoint=str(ck), stop=lambda: calls.append(1) or len(calls) == 11))
    assert cut.extra["interrupted"] and len(calls) == 11 and "polish" not in cut.extra
    assert (cut.path, cut.mi, cut.episodes, cut.effort) == (trained.path, trained.mi, 60, 60)
    resumed = run_planner("rl", problem, np.random.default_rng(999), make_options("rl", resume=str(ck)))
    assert (resumed.path, resumed.mi, resumed.extra["polish"]) == (whole.path, whole.mi, whole.extra["polish"])

    starts, asked = [model.world.shortest_path(0, 26)] * 3, []
    part = climb_each(problem, starts, np.random.default_rng(9), 10, lambda ran, best: asked.append(ran) or ran == 5)
    by_hand = np.random.default_rng(9)
    assert part == [hill_climb(problem, starts[0], by_hand, 4), hill_climb(problem, starts[1], by_hand, 1)]
    assert asked == [0, 1, 2, 3, 4, 5]


def test_polish_from_elites_climbs_from_each_basin_with_a_share_of_the_trials(model, tmp_path):
    """polish_from="elites" trains as polish_from="best" does, then climbs from the best walk and
    from each other basin's walk the run kept (its final checkpoint's elites), 301 trials as 101 +
    100 + 100 drawn in turn from the generator spawned at the start; the answer is the best climb
    (recomputed here by hand), never below the best-only run's start; the split alone is checked on
    walks of its own, since RL's walks may differ across machines; bad uses get one line."""
    from robot_ipp.planners.local_search import hill_climb
    from robot_ipp.planners.rl import climb_each, load_checkpoint

    problem, ck = Problem(model, 0, 26, 30.0), tmp_path / "el.pt"
    common = {"episodes": 60, "imitate_elites": 3, "polish": 301}
    best = run_planner("rl", problem, np.random.default_rng(4), v1_options(**common))
    res = run_planner("rl", problem, np.random.default_rng(4),
                      v1_options(**common, polish_from="elites", checkpoint=str(ck)))
    assert [c["avg_reward"] for c in res.extra["curve"]] == [c["avg_reward"] for c in best.extra["curve"]]
    elites = [p for _, p in load_checkpoint(ck)["elites"]]
    assert len(elites) >= 2 and elites[0] == load_checkpoint(ck)["best"]["path"]  # basins, the best first
    rng, shares = np.random.default_rng(4).spawn(1)[0], {3: (101, 100, 100), 2: (151, 150)}[len(elites)]
    climbs = [hill_climb(problem, w, rng, n) for w, n in zip(elites, shares)]  # the v1 defaults' classic climb
    won = int(np.argmax([c.mi for c in climbs]))
    assert (res.path, res.mi, res.extra["polish"]["won"]) == (climbs[won].path, climbs[won].mi, won)
    assert res.extra["polish"]["starts"] == [[pytest.approx(model.f(w), rel=1e-12), c.mi] for w, c in zip(elites, climbs)]
    assert res.extra["polish"]["starts"][0][0] == pytest.approx(best.extra["polish"]["mi_before"], rel=1e-12)
    assert res.extra["polish"]["start_walks"] == elites
    assert res.mi >= res.extra["polish"]["mi_before"] and res.effort == 361
    # with one basin kept "elites" is the best walk alone: the climb of "best"; with no climb, nothing climbs
    alone = {"episodes": 60, "imitate_elites": 1, "polish": 301}
    one = run_planner("rl", problem, np.random.default_rng(4), v1_options(**alone, polish_from="elites"))
    only_best = run_planner("rl", problem, np.random.default_rng(4), v1_options(**alone))
    assert (one.path, one.mi, one.extra["polish"]) == (only_best.path, only_best.mi, only_best.extra["polish"])
    unclimbed = run_planner("rl", problem, np.random.default_rng(4), v1_options(episodes=60, imitate_elites=3, polish_from="elites"))
    assert "polish" not in unclimbed.extra and unclimbed.mi == best.extra["polish"]["mi_before"]
    # the split alone (numpy draws only, so the same on any machine): 10 trials as 4 + 3 + 3, in turn,
    # from the shortest walk, which every climb here rises from (so the comparison has teeth)
    starts = [model.world.shortest_path(0, 26)] * 3
    split, by_hand = climb_each(problem, starts, np.random.default_rng(9), 10), np.random.default_rng(9)
    assert split == [hill_climb(problem, w, by_hand, n) for w, n in zip(starts, (4, 3, 3))]
    assert all(c.steps for c in split) and len({tuple(c.path) for c in split}) == 3
    with pytest.raises(UserError, match=r"polish_from \(--polish-from\) must be 'best' or 'elites'"):
        run_planner("rl", problem, np.random.default_rng(0), v1_options(episodes=10, polish_from="all"))


def test_elites_keep_the_best_walk_of_each_basin():
    """Clearing by Jaccard distance of vertex sets: a walk within the distance of a kept walk competes
    with it (the better stays), a walk far from every kept one joins, and only ``size`` basins stay."""
    from robot_ipp.planners.rl import Elites, jaccard_distance

    assert jaccard_distance({0, 1, 2, 3}, {0, 1, 2, 4}) == pytest.approx(1 - 3 / 5)
    el = Elites(size=2, distance=0.5)
    a, a_better, a_worse = [0, 1, 2, 3, 0], [0, 3, 2, 1, 0], [0, 1, 2, 0]  # one basin: distances 0 and 0.25
    b, c = [0, 5, 6, 7, 0], [0, 8, 9, 0]
    el.offer(1.0, a)
    el.offer(2.0, b)
    assert el.walks == [(2.0, b), (1.0, a)]
    el.offer(0.5, a_worse)  # a's basin, worse than a: dropped
    assert el.walks == [(2.0, b), (1.0, a)]
    el.offer(1.5, a_better)  # a's basin, better: replaces a
    assert el.walks == [(2.0, b), (1.5, a_better)]
    el.offer(0.2, c)  # a third basin below both kept ones: the worst beyond size is dropped
    assert el.walks == [(2.0, b), (1.5, a_better)]
    el.offer(3.0, c)
    assert el.walks == [(3.0, c), (2.0, b)]
    el.offer(2.5, [0, 5, 6, 8, 9, 0])  # near both b (0.4) and c (0.4) and better than b only: both stay
    assert el.walks == [(3.0, c), (2.0, b)]


def test_elites_invariants_under_random_offers():
    """Random offers: the kept walks are offered ones, best first, at most ``size``, no two within the
    distance of each other, and the best walk offered is always among them."""
    from robot_ipp.planners.rl import Elites, jaccard_distance

    rng = np.random.default_rng(0)
    for _ in range(50):
        el = Elites(size=3, distance=0.4)
        offered = []
        for _ in range(30):
            walk = [0] + [int(v) for v in rng.choice(np.arange(1, 9), size=int(rng.integers(2, 6)), replace=False)] + [0]
            f = float(rng.random())
            el.offer(f, walk)
            offered.append((f, walk))
        fs = [f for f, _ in el.walks]
        assert fs == sorted(fs, reverse=True) and 1 <= len(el.walks) <= 3
        for i, (_, p) in enumerate(el.walks):
            for _, q in el.walks[i + 1:]:
                assert jaccard_distance(set(p), set(q)) >= 0.4
        assert all(w in offered for w in el.walks)
        assert el.walks[0] == max(offered, key=lambda w: w[0])


def test_imitate_elites_replays_a_runner_up_basins_walk(model, tmp_path):
    """With imitate_elites=3 the replay also holds the last transition of a kept walk other than the
    best one many times; with 1 (v1's) only the best walk is re-inserted."""
    def run(elites):
        ck = tmp_path / f"el{elites}.pt"
        res = run_planner("rl", Problem(model, 0, 26, 25.0), np.random.default_rng(1),
                          v1_options(episodes=200, imitate_elites=elites, checkpoint=str(ck)))
        return res, load_checkpoint(ck)

    res, blob = run(3)
    walks = [p for _, p in blob["elites"]]
    assert walks[0] == res.path and len(walks) >= 2
    assert max(last_transition_copies(blob, p) for p in walks[1:]) >= 5
    plain, plain_blob = run(1)
    assert plain_blob["elites"] is None and last_transition_copies(plain_blob, plain.path) >= 10


def test_elite_until_zero_plans_as_the_best_walk_alone(model):
    """elite_until=0 stops runner-up imitation from the first round: the same seed then learns and
    plans exactly as imitate_elites=1 (the basins are still kept but imitate nothing); at 1 it differs."""
    def run(**kw):
        res = run_planner("rl", Problem(model, 0, 26, 25.0), np.random.default_rng(1), v1_options(episodes=200, **kw))
        return res.path, res.mi, [{k: v for k, v in c.items() if k != "wall_s"} for c in res.extra["curve"]]

    plain = run(imitate_elites=1)
    assert run(imitate_elites=3, elite_until=0.0) == plain
    assert run(imitate_elites=3, elite_until=1.0) != plain


@pytest.mark.parametrize("bad,message", [({"imitate_elites": 0}, r"imitate_elites \(--imitate-elites\) must be an integer >= 1"),
                                         ({"imitate_elites": 2.0}, r"imitate_elites \(--imitate-elites\) must be an integer >= 1"),
                                         ({"elite_distance": 0.0}, "elite_distance must be in"),
                                         ({"elite_distance": float("nan")}, "elite_distance must be in"),
                                         ({"elite_until": 1.5}, "elite_until must be in"),
                                         ({"elite_until": float("nan")}, "elite_until must be in")])
def test_elite_options_are_checked(model, bad, message):
    with pytest.raises(UserError, match=message):
        run_planner("rl", Problem(model, 0, 0, 20.0), np.random.default_rng(0), make_options("rl", episodes=10, **bad))


def test_the_search_defaults_and_the_v1_defaults():
    """The search defaults (six since 2026-12-18, the climb's three since 2026-12-24: README, "The
    paper's comparison"), and the v1 defaults they replaced: each v1 value is its option's NEUTRAL one, so a kept run of the v1 defaults that names them
    keeps the fingerprint it was saved with; go_explore_min_steps is the int 25 that kept runs name
    (a fingerprint is the options' JSON, where 25 and 25.0 differ)."""
    from robot_ipp.planners import options_fingerprint

    d = RLOptions()
    assert {k: getattr(d, k) for k in RLOptions.V1} == {"imitate_elites": 3, "go_explore": 2, "go_explore_from": "elites",
                                                        "go_explore_min_steps": 25, "polish_share": 0.4, "polish_from": "elites",
                                                        "polish_fresh": True, "polish_distinct": True, "polish_anneal": 0.05}
    assert d.polish_shift == 0.0  # measured, not a default (its NEUTRAL value: the kept runs keep their fingerprints)
    assert type(d.go_explore_min_steps) is int
    assert options_fingerprint("rl", go_explore_min_steps=25.0) == options_fingerprint("rl")  # a whole number: the int
    assert RLOptions(go_explore_min_steps=10.01).go_explore_min_steps == 10.01
    assert all(RLOptions.NEUTRAL[k] == v for k, v in RLOptions.V1.items())
    assert options_fingerprint("rl", episodes=5000, **RLOptions.V1) == "009ff8271070"  # the kept v1 runs' (area_one)
    assert options_fingerprint("rl", episodes=5000) != "009ff8271070"


CLIMB_VALUES = {"polish_shift": (0.0, 0.5, 1.0), "polish_fresh": (False, True), "polish_distinct": (False, True),
                "polish_anneal": (0.0, 0.05, 0.1)}
"""values of each climb-only option (``rl.CLIMB_RULE_OPTIONS``), its NEUTRAL value first"""


@pytest.mark.parametrize("name", sorted(CLIMB_VALUES))
def test_a_climb_option_is_left_out_of_the_fingerprint_of_a_run_that_does_not_climb(name):
    """A run that does not climb (no polish, no share, or a share that rounds to no trial) has the
    same fingerprint whatever the climb's rule is, so the kept runs that only trained keep theirs; a
    run that climbs has a fingerprint per value, its NEUTRAL one that of the runs kept before the
    option existed."""
    from robot_ipp.planners import beyond_defaults, options_fingerprint
    from robot_ipp.planners.rl import CLIMB_RULE_OPTIONS

    assert set(CLIMB_VALUES) == CLIMB_RULE_OPTIONS and CLIMB_VALUES[name][0] == RLOptions.NEUTRAL[name]
    values = CLIMB_VALUES[name]
    for trains in ({"polish_share": 0.0}, {"polish_share": 0.01, "episodes": 10}, RLOptions.V1):
        prints = {options_fingerprint("rl", **{**trains, name: v}) for v in values}
        assert len(prints) == 1 and all(name not in beyond_defaults("rl", {**trains, name: v}) for v in values)
    for climbs in ({}, {"polish_share": 0.0, "polish": 100}):
        prints = [options_fingerprint("rl", **{**climbs, name: v}) for v in values]
        assert len(set(prints)) == len(values)
        today = getattr(RLOptions(), name)
        assert prints[values.index(today)] == options_fingerprint("rl", **climbs)
        assert name not in beyond_defaults("rl", {**climbs, name: today})
        other = next(v for v in values if v != today)
        assert beyond_defaults("rl", {**climbs, name: other})[name] == other


def test_the_climbs_rule_is_checked_and_its_defaults_changed_on_2026_12_24():
    """polish_shift in [0, 1] and polish_anneal >= 0 and finite, else one line; today's rule is fresh
    detours, distinct trials and annealing from 0.05 nats; the v2 defaults (``RLOptions.V2``: the
    classic climb) keep the fingerprint of their kept runs, today's defaults have another."""
    from robot_ipp.planners import options_fingerprint
    from robot_ipp.planners.local_search import CLASSIC

    for bad in (-0.1, 1.5, float("nan")):
        with pytest.raises(UserError, match=r"polish_shift \(--polish-shift\) must be in \[0, 1\]"):
            check_options(RLOptions(episodes=10, polish_shift=bad))
    for bad in (-0.1, float("inf"), float("nan"), "0.1", True):
        with pytest.raises(UserError, match=r"polish_anneal \(--polish-anneal\) must be >= 0 and finite"):
            check_options(RLOptions(episodes=10, polish_anneal=bad))
    for name in ("polish_fresh", "polish_distinct"):  # rl_variants --set keeps a word it cannot parse as JSON
        for bad in ("no", 1, None):
            with pytest.raises(UserError, match=rf"{name} \(--{name.replace('_', '-')}\) must be true or false"):
                check_options(RLOptions(episodes=10, **{name: bad}))
    assert RLOptions().climb_rule() == ClimbRule(shift=0.0, fresh=True, distinct=True, anneal=0.05)
    for name, other in (("shift", 0.5), ("fresh", False), ("distinct", False), ("anneal", 0.2)):  # each to its own field
        assert RLOptions(**{f"polish_{name}": other}).climb_rule() == RLOptions().climb_rule()._replace(**{name: other})
    assert RLOptions(**RLOptions.V2).climb_rule() == CLASSIC
    assert all(RLOptions.NEUTRAL[k] == v for k, v in RLOptions.V2.items())
    assert options_fingerprint("rl", episodes=5000, **RLOptions.V2) == "eac3667d0bcd"  # the v2 defaults' kept runs
    assert options_fingerprint("rl", episodes=5000) != "eac3667d0bcd"


def test_beyond_defaults_leaves_out_an_inert_option_given_at_another_value():
    """A run that does not climb names no polish_shift in its cell, whatever value it was given
    (it is inert there); a run that climbs names it."""
    from robot_ipp.planners import beyond_defaults

    for shift in (0.5, 1.0):
        assert beyond_defaults("rl", {"polish_share": 0.0, "polish_shift": shift}) == {"polish_share": 0.0}
        assert beyond_defaults("rl", {"polish": 100, "polish_share": 0.0, "polish_shift": shift}) == {
            "polish": 100, "polish_share": 0.0, "polish_shift": shift}


def test_a_run_with_another_climb_is_the_climb_of_the_kept_runs_start_walks(model):
    """The climb-only options change neither the training nor the walks the climb starts from, so the
    cell of a run with other ones (a full bench-paper cell, planned here: shift 0.5, or today's rule)
    is what ``rl_variants.reclimbed`` derives from the cell of the v2 defaults (the classic climb) with
    the same seed: the same answer, climb record and effort (two configurations, each climbing to
    another walk than the classic climb does). This is why the comparison table's RL rows of today's
    defaults can be derived from the v2 defaults' kept runs."""
    import importlib.util
    from pathlib import Path

    from robot_ipp.bench.paper import run_cell
    from robot_ipp.planners import options_fingerprint

    spec = importlib.util.spec_from_file_location("rl_variants", Path(__file__).parent.parent / "benchmarks" / "rl_variants.py")
    rl_variants = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(rl_variants)
    v2, today = {"episodes": 100, **RLOptions.V2}, {k: getattr(RLOptions(), k) for k in RLOptions.V2}
    for (end, budget, seed), change in itertools.product(((26, 30.0, 4), (0, 35.0, 1)), ({"polish_shift": 0.5}, today)):
        cell = {"world": "area_one", "start": 0, "end": end, "budget": budget, "planner": "rl", "seed": seed}
        kept = run_cell({**cell, "options": v2, "defaults": options_fingerprint("rl", **v2)})
        options = rl_variants.reclimbed_cell(kept, change)["options"]
        full = run_cell({**cell, "options": options, "defaults": options_fingerprint("rl", **options)})
        derived = rl_variants.reclimbed(kept, change, model)
        assert kept["path"] != full["path"] and kept["polish"]["start_walks"] == full["polish"]["start_walks"]
        assert (derived["path"], derived["mi"], derived["polish"], derived["effort"], derived["options"], derived["defaults"]) == \
            (full["path"], full["mi"], full["polish"], full["effort"], full["options"], full["defaults"])
        assert derived["best_at"] == kept["best_at"] == full["best_at"]
        moved = {**kept, "path": full["path"]}  # a kept walk its climb does not replay to
        with pytest.raises(UserError, match="its climb replayed here ends at .* not at its kept walk"):
            rl_variants.reclimbed(moved, change, model)


def test_the_defaults_plan_any_number_of_episodes(model):
    """The climb's share of a run of 1 or 2 episodes rounds to nothing or leaves one to train: every
    --episodes >= 1 plans (a valid walk), as it did before the climb was a default."""
    for n, trained in ((1, 1), (2, 1), (3, 2)):
        res = run_planner("rl", Problem(model, 0, 26, 30.0), np.random.default_rng(0), make_options("rl", episodes=n))
        assert (res.episodes, res.effort) == (trained, n)


def test_polish_alone_climbs_on_top_of_the_episodes_in_the_cli_and_the_variants():
    """``climb_on_top``: ``polish`` without ``polish_share`` (absent or None) sets the share to 0, so the
    trials come on top of the episodes; a given share, or no polish, is left as it is. The CLI and
    ``rl_variants`` both use it."""
    from robot_ipp.planners import climb_on_top, make_options

    assert climb_on_top({"polish": 300}) == {"polish": 300, "polish_share": 0.0}
    assert climb_on_top({"polish": 300, "polish_share": None})["polish_share"] == 0.0
    assert climb_on_top({"polish": 300, "polish_share": 0.3}) == {"polish": 300, "polish_share": 0.3}
    assert climb_on_top({"polish": None, "polish_share": None}) == {"polish": None, "polish_share": None}
    assert climb_on_top({"episodes": 10}) == {"episodes": 10}
    assert make_options("rl", **climb_on_top({"polish": 300})).polish_share == 0.0 < make_options("rl").polish_share


def _state_of_random_walks(model, opts, rng):
    """A fresh training state of area_one <0, 26, 25 m> (on the CPU) whose replay holds six random
    walks within A', stored as the episodes that took them would be, and the neighbour mask."""
    from robot_ipp.planners.rl import neighbour_mask, new_state, store_walk, walk_rewards

    problem = Problem(model, 0, 26, 25.0)
    env = IPPEnv(model, 0, 26, 25.0)
    st = new_state(problem, opts, rng, torch.device("cpu"), env.max_len)
    for _ in range(6):
        env.reset()
        path = [0]
        while not env.done:
            a = int(rng.choice(env.valid_actions()))
            env.step(a)
            path.append(a)
        store_walk(st.replay, path, walk_rewards(env, path), opts, 26, 25.0)
    return st, torch.from_numpy(neighbour_mask(problem, opts))


def test_train_step_is_one_double_dqn_step_on_the_sampled_batch(model):
    """train_step against the formulas, row by row on the batch it samples: y = R + gamma^(|s''| -
    |s|) (1 - done) Q_target(s'', argmax_a [Q(s'', a) + mask]) (the online network picks, the
    target network values; n-step returns R), the loss the IS-weighted mean Huber loss of Q(s, a)
    against y, new priorities (|Q(s, a) - y| + eps)^alpha, and the target network copied every
    ``target_every`` updates."""
    import copy

    from robot_ipp.planners.rl import train_step

    opts = RLOptions(episodes=100, gamma=0.9, n_step=3, batch_size=16, target_every=2)
    rng = np.random.default_rng(4)
    st, mask = _state_of_random_walks(model, opts, rng)
    with torch.no_grad():  # a target network other than the online one, so the two roles differ
        for p in st.target.parameters():
            p.add_(0.05 * torch.randn_like(p))
    n = len(st.replay)  # unequal priorities, so the IS weights differ
    st.replay.update_priorities(np.arange(n), np.linspace(0.1, 3.0, n))
    beta = 0.5
    b = st.replay.sample(opts.batch_size, beta, copy.deepcopy(rng))  # the batch train_step will draw
    seq = torch.from_numpy(b.seq)
    with torch.no_grad():
        q, q_target = st.qnet(seq), st.target(seq)
    want_y, want_q = [], []
    for i in range(len(b.seq)):
        s, boot, a = int(b.s_len[i]), int(b.boot[i]), int(b.action[i])
        pick = int(torch.argmax(q[i, boot - 1] + mask[int(b.seq[i, boot - 1])]))
        nxt = 0.0 if b.done[i] else float(q_target[i, boot - 1, pick])
        want_y.append(float(b.reward[i]) + 0.9 ** (boot - s) * nxt)
        want_q.append(float(q[i, s - 1, a]))
    err = np.array(want_q) - np.array(want_y)
    huber = np.where(np.abs(err) < 1.0, 0.5 * err**2, np.abs(err) - 0.5)
    assert b.done.any() and not b.done.all() and (b.boot - b.s_len > 1).any()  # every term is exercised
    assert np.ptp(b.weight) > 0.1
    before = [p.detach().clone() for p in st.qnet.parameters()]
    loss = train_step(st, opts, rng, mask, beta, torch.device("cpu"))
    assert loss == pytest.approx(float(np.mean(b.weight * huber)), rel=1e-5)
    last = {int(k): i for i, k in enumerate(b.slot)}  # a slot drawn twice keeps its last error
    leaves = st.replay.tree.tree[st.replay.tree.size + np.array(list(last))]
    assert leaves == pytest.approx((np.abs(err[list(last.values())]) + st.replay.eps) ** opts.per_alpha, rel=1e-4)
    assert any(not torch.equal(p, q0) for p, q0 in zip(st.qnet.parameters(), before))  # a gradient step was taken
    assert st.updates == 1 and not all(torch.equal(a, c) for a, c in zip(st.target.parameters(), st.qnet.parameters()))
    train_step(st, opts, rng, mask, beta, torch.device("cpu"))
    assert st.updates == 2 and all(torch.equal(a, c) for a, c in zip(st.target.parameters(), st.qnet.parameters()))


def test_train_step_steps_on_its_own_batchs_gradient_clipped_to_grad_clip(model):
    """train_step's gradient is the clipped gradient of its own batch alone: with a grad_clip far
    below the raw gradient's norm the gradient it steps on has norm exactly grad_clip, and a second
    step leaves the same gradient as that step taken from a copy whose gradients were cleared (none
    is carried over from the step before)."""
    import copy

    from robot_ipp.planners.rl import train_step

    cpu = torch.device("cpu")
    opts = RLOptions(episodes=100, n_step=3, batch_size=16, grad_clip=1e-3)
    rng = np.random.default_rng(4)
    st, mask = _state_of_random_walks(model, opts, rng)

    def grad(s):
        return torch.cat([p.grad.flatten() for p in s.qnet.parameters() if p.grad is not None])

    raw = copy.deepcopy(st)  # the same step unclipped: its gradient is far above 10 grad_clip
    train_step(raw, RLOptions(episodes=100, n_step=3, batch_size=16, grad_clip=1e9), copy.deepcopy(rng), mask, 0.5, cpu)
    assert float(grad(raw).norm()) > 100 * opts.grad_clip
    train_step(st, opts, rng, mask, 0.5, cpu)
    assert float(grad(st).norm()) == pytest.approx(opts.grad_clip, rel=1e-4)
    fresh, fresh_rng = copy.deepcopy(st), copy.deepcopy(rng)
    for p in fresh.qnet.parameters():
        p.grad = None
    train_step(st, opts, rng, mask, 0.5, cpu)
    train_step(fresh, opts, fresh_rng, mask, 0.5, cpu)
    assert float((grad(st) - grad(fresh)).norm()) <= 1e-6 * float(grad(fresh).norm())


def test_learn_stores_each_episodes_steps_as_its_n_step_windows(model, monkeypatch):
    """Every transition learn puts into the replay is an n-step window of its episode's own steps,
    one per step, in order: |s| the path's length before the step, its action, R = sum_j gamma^j
    r_{t+j} over the window, done exactly when the window reaches the episode's end, s'' the path
    after the window's last step (one environment, no self-imitation, no Go-Explore)."""
    from robot_ipp.planners.replay import PrioritizedReplay

    steps, adds = [], []
    real_step, real_add = IPPEnv.step, PrioritizedReplay.add

    def env_spy(self, a):
        before = len(self.path)
        out = real_step(self, a)
        steps.append((before, int(a), out[1], out[2], list(self.path)))
        return out

    def add_spy(self, seq, s_len, action, reward, done, end=-1, budget=0.0):
        adds.append((list(seq), int(s_len), int(action), float(reward), bool(done)))
        return real_add(self, seq, s_len, action, reward, done, end, budget)

    monkeypatch.setattr(IPPEnv, "step", env_spy)
    monkeypatch.setattr(PrioritizedReplay, "add", add_spy)
    o = v1_options(episodes=12, envs=1, n_step=3, gamma=0.9, learning_starts=10**6, greedy_every=10**6,
                   imitate_every=0)
    run_planner("rl", Problem(model, 0, 26, 22.5), np.random.default_rng(3), o)
    want, episode = [], []
    for st in steps:
        episode.append(st)
        if st[3]:  # the episode's end: its windows, in order
            n = len(episode)
            for t in range(n):
                last = min(t + 3, n) - 1
                ret = sum(0.9**j * episode[t + j][2] for j in range(last - t + 1))
                want.append((episode[last][4], episode[t][0], episode[t][1], ret, t + 3 >= n))
            episode = []
    assert len(want) == len(steps) and sum(w[4] for w in want) >= 12 and any(not w[4] for w in want)
    assert [(w[0], w[1], w[2], w[4]) for w in want] == [(a[0], a[1], a[2], a[4]) for a in adds]
    assert [a[3] for a in adds] == pytest.approx([w[3] for w in want], rel=1e-12)


def test_learn_explores_away_from_the_vertices_its_episode_visited(model, monkeypatch):
    """Each exploring step of learn's episodes gets its own episode's visited set: exactly the
    vertices of the walk so far (constrained exploration draws the unvisited of A' first)."""
    from robot_ipp.planners import rl as rl_module

    seen = []
    real_explore = rl_module.explore

    def spy(env, visited, naive, rng):
        seen.append((set(visited), set(env.path)))
        return real_explore(env, visited, naive, rng)

    monkeypatch.setattr(rl_module, "explore", spy)
    run_planner("rl", Problem(model, 0, 26, 25.0), np.random.default_rng(0),
                v1_options(episodes=8, envs=4, learning_starts=10**6, greedy_every=10**6, imitate_every=0))
    assert sum(len(p) > 1 for _, p in seen) > 20  # mid-walk exploring steps, not only first ones
    assert all(v == p for v, p in seen)


def test_each_valid_greedy_rollout_is_offered_as_an_answer(model, monkeypatch):
    """Every ``greedy_every`` episodes the greedy rollout's walk is offered to the run's answers when
    it is valid (at its f_D), and only then (every other rollout here is the constrained one, always
    valid, so both cases occur)."""
    from robot_ipp.planners import rl as rl_module

    log, calls = [], []
    real_rollout, real_offer = rl_module.greedy_rollout, rl_module.TrainState.offer

    def rollout_spy(env, qnet, mask_np, device, constrained=False):
        calls.append(constrained)
        out = real_rollout(env, qnet, mask_np, device, constrained=len(calls) % 2 == 0 or constrained)
        log.append(("rollout", out))
        return out

    def offer_spy(self, f, path):
        log.append(("offer", (f, list(path))))
        real_offer(self, f, path)

    monkeypatch.setattr(rl_module, "greedy_rollout", rollout_spy)
    monkeypatch.setattr(rl_module.TrainState, "offer", offer_spy)
    run_planner("rl", Problem(model, 0, 26, 25.0), np.random.default_rng(0),
                v1_options(episodes=40, envs=4, greedy_every=4, learning_starts=10**6, imitate_every=0))
    rollouts = [i for i, e in enumerate(log) if e[0] == "rollout"]
    assert len(rollouts) == 10 and any(log[i][1][0] for i in rollouts) and not all(log[i][1][0] for i in rollouts)
    for i in rollouts:
        valid, f, path = log[i][1]
        offered = i + 1 < len(log) and log[i + 1] == ("offer", (f, path))
        assert offered == valid


def test_learn_keeps_its_books(model, monkeypatch):
    """Algorithm 2's loop, its bookkeeping checked on a short run (v1 options, no greedy rollouts,
    no self-imitation, so every environment step is an episode's): rounds of ``envs`` episodes;
    env_steps the episodes' steps; replay_ratio gradient steps per environment step once the
    replay holds max(learning_starts, batch) transitions, each with beta = beta0 + (1 - beta0)
    min(1, n / N) at its round's start; only valid walks offered as answers, at their f_D; one
    learning-curve point per ``epoch_episodes`` with the epsilon of its last round."""
    from robot_ipp.planners import check_answer
    from robot_ipp.planners import rl as rl_module

    calls, offered, dones = [], [], []
    real_step, real_offer, real_env_step = rl_module.train_step, rl_module.TrainState.offer, IPPEnv.step

    def step_spy(st, opts, rng, mask, beta, device):
        calls.append((st.episodes, st.env_steps, len(st.replay), beta))
        return real_step(st, opts, rng, mask, beta, device)

    def offer_spy(self, f, path):
        offered.append((f, list(path)))
        real_offer(self, f, path)

    def env_spy(self, a):
        out = real_env_step(self, a)
        dones.append(out[2])
        return out

    monkeypatch.setattr(rl_module, "train_step", step_spy)
    monkeypatch.setattr(rl_module.TrainState, "offer", offer_spy)
    monkeypatch.setattr(IPPEnv, "step", env_spy)
    problem = Problem(model, 0, 26, 22.5)
    knobs = {"episodes": 60, "envs": 4, "epoch_episodes": 10, "learning_starts": 40, "batch_size": 16,
             "replay_ratio": 0.25, "greedy_every": 1000, "imitate_every": 0}
    o = v1_options(**knobs)
    res = run_planner("rl", problem, np.random.default_rng(2), o)
    assert res.episodes == 60 and sum(dones) == 60 and res.extra["env_steps"] == len(dones)
    # epochs of 10 in rounds of 4: an epoch ends inside a round, at its own count, with that round's epsilon
    assert [p["episodes"] for p in res.extra["curve"]] == [10, 20, 30, 40, 50, 60]
    for point in res.extra["curve"]:
        assert point["epsilon"] == pytest.approx(epsilon(o, 4 * ((point["episodes"] - 1) // 4)), rel=1e-12)
    assert len(calls) == res.extra["updates"] > 0
    first_at = calls[0][1]
    assert calls[0][2] >= 40  # the replay held learning_starts transitions before the first gradient step
    assert 0.25 * (len(dones) - first_at) - 4 <= len(calls) <= 0.25 * len(dones) + 1  # a quarter step per env step
    for episodes, _, _, beta in calls:
        assert episodes % 4 == 0  # a round's episodes count only once it has ended
        assert beta == pytest.approx(o.per_beta0 + (1 - o.per_beta0) * min(1.0, episodes / 60), rel=1e-12)
    # every valid episode's walk, and only those, is offered: as many as the epochs' valid shares say
    assert len(offered) == round(sum(10 * p["valid_frac"] for p in res.extra["curve"])) > 0
    for f, p in offered:
        check_answer(problem, p)
        assert f == pytest.approx(model.f(p), rel=1e-9)
    assert res.mi == pytest.approx(max(f for f, _ in offered), rel=1e-12)


# ------------------------------------------------------------------ closed forms of the parts (mutation tests)


def test_epsilon_starts_at_eps_start_and_falls_to_eps_end_over_the_decay():
    """epsilon = start + (end - start) min(1, n / D), D = min(eps_decay_epochs * epoch_episodes, N // 2):
    a given eps_start is where it begins (fine-tuning's 0.3), and the decay counts whole epochs."""
    tuned = RLOptions(episodes=5000, eps_start=0.3)
    assert epsilon(tuned, 0) == pytest.approx(0.3) and epsilon(tuned, 1250) == pytest.approx(0.25)
    assert epsilon(tuned, 2500) == pytest.approx(0.2)
    short = RLOptions(episodes=5000, eps_decay_epochs=2, epoch_episodes=10)  # D = 20
    assert epsilon(short, 10) == pytest.approx(0.55) and epsilon(short, 20) == pytest.approx(0.2)
    assert epsilon(RLOptions(episodes=300), 75) == pytest.approx(0.9 - 0.7 * 75 / 150)  # D = N // 2 = 150
    assert epsilon(RLOptions(episodes=1), 0) == pytest.approx(0.9)  # D is at least 1


def test_normalised_coords_centre_the_bounding_box_on_its_longer_half_side(model):
    """(v - centre) / s: centre the bounding box's, s half its longer side, so the longer axis spans
    exactly [-1, 1] and the other is centred on 0."""
    problem = Problem(model, 0, 0, 20.0)
    v = model.world.vertices
    lo, hi = v.min(axis=0), v.max(axis=0)
    s = max(hi - lo) / 2
    got = normalised_coords(problem).double().numpy()
    assert np.allclose(got, (v - (lo + hi) / 2) / s, atol=1e-6)
    long_axis = int(np.argmax(hi - lo))
    assert got[:, long_axis].min() == pytest.approx(-1.0, abs=1e-6) and got[:, long_axis].max() == pytest.approx(1.0, abs=1e-6)
    assert np.allclose(got.min(axis=0) + got.max(axis=0), 0.0, atol=1e-6)


def test_budget_features_of_a_partial_walk_by_hand(model):
    """The step-by-step features of <0, 26, 30> along 0 -> 1 -> 3: (x, y), B_r / B and
    (B_r - ShortestPath(v, v_t)) / B, B_r from the edge lengths of the walk so far (v_t's distances,
    not v_s's)."""
    problem = Problem(model, 0, 26, 30.0)
    net = QNet(normalised_coords(problem), hidden=8, embed=4, budget=BudgetContext.of(problem))
    seen = []
    net.embed.register_forward_hook(lambda mod, inp, out: seen.append(inp[0].detach().double().numpy()))
    w, walk = model.world, [0, 1, 3]
    q, hc = net.step(torch.tensor([0]))
    for a in walk[1:]:
        q, hc = net.step(torch.tensor([a]), hc)
    coords = normalised_coords(problem).double().numpy()
    for t, v in enumerate(walk):
        rem = 30.0 - sum(w.edge_length[(walk[i], walk[i + 1])] for i in range(t))
        want = [*coords[v], rem / 30.0, (rem - w.shortest[v, 26]) / 30.0]
        assert seen[t][0] == pytest.approx(want, abs=1e-6)
    assert w.shortest[3, 26] != w.shortest[3, 0]  # start and end distances differ (so the check has teeth)


def test_naive_exploration_draws_every_neighbour_uniformly(model):
    """Naive exploration: a uniform draw over all neighbours of v_k, whatever the budget or the visits."""
    env = IPPEnv(model, 0, 0, 2.0)  # no step fits: A' is empty
    env.reset()
    nbrs = list(model.world.neighbours[0])
    rng = np.random.default_rng(0)
    draws = [explore(env, {0, *nbrs}, naive=True, rng=rng) for _ in range(300 * len(nbrs))]
    counts = [draws.count(a) for a in nbrs]
    assert set(draws) == set(nbrs) and min(counts) > 200 and max(counts) < 400


def test_constrained_exploration_draws_the_unvisited_of_a_prime_uniformly(model):
    """Constrained: uniform over the unvisited vertices of A' while there are some, then over A'."""
    env = IPPEnv(model, 0, 26, 30.0)
    env.reset()
    valid = env.valid_actions()
    assert len(valid) >= 2
    rng = np.random.default_rng(1)
    fresh = valid[1:]
    draws = [explore(env, {0, valid[0]}, naive=False, rng=rng) for _ in range(300 * len(fresh))]
    assert set(draws) == set(fresh) and min(draws.count(a) for a in fresh) > 200
    everything = [explore(env, {0, *valid}, naive=False, rng=rng) for _ in range(100 * len(valid))]
    assert set(everything) == set(valid)


def test_greedy_rollout_takes_the_argmax_of_q_plus_the_mask_of_v_k(model):
    """greedy_rollout: each step argmax(Q + Q_m[v_k]), Q_m = 0 on v_k's neighbours, M elsewhere: with
    Q(a) = a, the largest neighbour of the current vertex, until v_t or an invalid step."""
    from robot_ipp.planners.rl import greedy_rollout, neighbour_mask

    problem = Problem(model, 0, 26, 30.0)
    n, w = model.world.n_vertices, model.world
    mask = neighbour_mask(problem, RLOptions())
    for u in range(n):
        assert (mask[u, w.neighbours[u]] == 0).all() and (np.delete(mask[u], w.neighbours[u]) == -1e6).all()

    class ByIndex:
        def step(self, ids, state=None, end=None, budget=None):
            return torch.arange(n, dtype=torch.float32).expand(len(ids), n), None

    valid, f, path = greedy_rollout(IPPEnv(model, 0, 26, 30.0), ByIndex(), mask, torch.device("cpu"))
    env, want = IPPEnv(model, 0, 26, 30.0), [0]
    env.reset()
    while True:
        a = max(w.neighbours[want[-1]])
        _, _, done, _, info = env.step(a)
        if done:
            break
        want.append(a)
    assert path[: len(want)] == want and len(want) > 2 and valid == info["valid"]


def test_n_step_returns_discount_each_later_reward_once_more():
    """With n_step 2, gamma 0.5: R_t = r_t + 0.5 r_{t+1}, the last window a single reward, all done at the end."""
    from robot_ipp.planners.replay import PrioritizedReplay
    from robot_ipp.planners.rl import store_walk

    buf = PrioritizedReplay(8, 8)
    store_walk(buf, [0, 1, 3, 4], [1.0, 2.0, 4.0], RLOptions(n_step=2, gamma=0.5), 4, 30.0)
    assert buf.reward[:3].tolist() == [2.0, 4.0, 4.0] and buf.done[:3].tolist() == [False, True, True]
    assert buf.boot[:3].tolist() == [3, 4, 4]


def test_go_explore_cell_is_the_floor_of_the_budget_share(model):
    """The budget bin is floor(cells * spent / B), not rounded: 7.5 m of 25 m in 3 bins is bin 0 (0.9);
    a walk of MI equal to the cell's keeps the first one."""
    from robot_ipp.planners.rl import archive_cell, archive_offer

    env = IPPEnv(model, 0, 26, 25.0)
    env.reset()
    for a in (1, 3, 4):
        env.step(a)
    cost = model.world.check_path([0, 1, 3, 4])
    assert cost == pytest.approx(7.5) and archive_cell(env, 3) == (4, 0)  # where round would give 1
    archive: dict = {}
    archive_offer(archive, env, 2.0, 3)
    other = IPPEnv(model, 0, 26, 25.0)
    other.reset()
    for a in (2, 3, 4):
        other.step(a)
    assert archive_cell(other, 3) == archive_cell(env, 3) and other.path != env.path
    archive_offer(archive, other, 2.0, 3)
    assert archive[(4, 0)] == (2.0, [0, 1, 3, 4])


def test_elites_at_exactly_the_distance_are_another_basin():
    """A walk whose Jaccard distance to a kept walk equals ``distance`` is of another basin (``<`` is the
    basin), so a worse one joins rather than being dropped."""
    from robot_ipp.planners.rl import Elites, jaccard_distance

    a, b = [0, 1, 2, 3, 0], [0, 1, 2, 4, 0]
    d = jaccard_distance(set(a), set(b))
    el = Elites(size=3, distance=d)
    el.offer(2.0, a)
    el.offer(1.0, b)
    assert el.walks == [(2.0, a), (1.0, b)]


def test_elite_turn_rotates_through_the_runner_up_basins():
    from robot_ipp.planners.rl import Elites, elite_turn

    el = Elites(size=4, distance=0.5)
    best, second, third = [0, 1, 3, 1, 0], [0, 5, 6, 0], [0, 8, 9, 8, 0]
    for f, p in ((3.0, best), (2.0, second), (1.0, third)):
        el.offer(f, p)
    assert [elite_turn(el, best, t) for t in range(4)] == [second, third, second, third]
    assert elite_turn(None, best, 0) is None and elite_turn(Elites(2, 0.5, [(1.0, best)]), best, 3) is None


def test_runner_up_imitation_ends_after_elite_until_of_the_run(model, monkeypatch):
    """A runner-up basin's walk is imitated at every imitation up to and including episode
    elite_until * N (here 30 of 60), none after it."""
    from robot_ipp.planners import rl

    log = []
    real_turn, real_store = rl.elite_turn, rl.store_walk

    def spy_turn(elites, best, turn):
        out = real_turn(elites, best, turn)
        log.append(("turn", turn, out))
        return out

    def spy_store(replay, path, rewards, opts, end, budget):
        log.append(("store", list(path)))
        return real_store(replay, path, rewards, opts, end, budget)

    monkeypatch.setattr(rl, "elite_turn", spy_turn)
    monkeypatch.setattr(rl, "store_walk", spy_store)
    run_planner("rl", Problem(model, 0, 26, 25.0), np.random.default_rng(1),
                v1_options(episodes=60, imitate_elites=3, elite_until=0.5, learning_starts=10**6, greedy_every=10**6))
    turns = [(i, e) for i, e in enumerate(log) if e[0] == "turn"]
    assert any(e[1] == 3 and e[2] is not None for _, e in turns)  # a runner-up at episode 30 (the check has teeth)
    for i, (_, turn, runner_up) in turns:
        stored = i + 1 < len(log) and log[i + 1] == ("store", runner_up)
        assert stored == (runner_up is not None and turn * 10 <= 30)


def test_share_trials_rounds_the_share_of_the_episodes():
    from robot_ipp.planners.rl import climb_trials, share_trials, within_effort

    assert share_trials(RLOptions(episodes=10, polish_share=0.35)) == 4  # round(3.5) = 4, not int's 3
    assert share_trials(RLOptions(episodes=10, polish_share=0.99)) == 9  # at least one episode trains
    assert share_trials(RLOptions()) == 2000 == climb_trials(RLOptions())  # 0.4 of the 5000 default
    assert share_trials(RLOptions(polish_share=0.00035)) == 2  # of the default 5000: a run that names no N climbs
    assert climb_trials(RLOptions(episodes=10, polish=7, polish_share=0.0)) == 7
    effort = within_effort(RLOptions(episodes=10, polish_share=0.35))
    assert (effort.episodes, effort.polish, effort.polish_share) == (6, 4, 0.0)


def test_climb_each_asks_with_the_trials_of_all_climbs_and_the_best_so_far(model):
    """ask(trials run in all the climbs so far, the best f_D of all of them): 9 trials over three
    climbs as 3 + 3 + 3 are asked at 0..8, and the best never falls."""
    from robot_ipp.planners.rl import climb_each

    problem = Problem(model, 0, 26, 30.0)
    starts = [model.world.shortest_path(0, 26)] * 3
    asked = []
    climbs = climb_each(problem, starts, np.random.default_rng(9), 9, lambda ran, best: asked.append((ran, best)) or False)
    assert [r for r, _ in asked] == list(range(9)) and len(climbs) == 3
    bests = [b for _, b in asked]
    assert all(a <= b for a, b in zip(bests, bests[1:])) and bests[0] == pytest.approx(model.f(starts[0]), rel=1e-12)
    assert max(c.mi for c in climbs[:1]) > model.f(starts[0])  # the first climb rose (so the checks have teeth)


def test_run_seed_is_the_seed_of_a_default_rng_only():
    from robot_ipp.planners.rl import run_seed

    assert run_seed(np.random.default_rng(7)) == 7
    assert run_seed(np.random.default_rng(7).spawn(1)[0]) is None
    assert run_seed(np.random.default_rng([1, 2])) is None


def test_a_checkpoint_round_trip_restores_every_field(model, tmp_path):
    """restore_state of a saved run: every field of the TrainState, the networks, the optimiser, the
    replay and the generator, as they were saved."""
    from robot_ipp.planners.rl import Elites, new_state, restore_state, save_checkpoint, store_walk, walk_rewards

    problem = Problem(model, 0, 26, 25.0)
    opts = RLOptions(episodes=100, imitate_elites=3)
    env = IPPEnv(model, 0, 26, 25.0)
    rng = np.random.default_rng(11)
    st = new_state(problem, opts, rng, torch.device("cpu"), env.max_len)
    walk = model.world.shortest_path(0, 26)
    store_walk(st.replay, walk, walk_rewards(env, walk), opts, 26, 25.0)
    st.episodes, st.env_steps, st.updates, st.update_credit = 40, 321, 17, 0.375
    st.curve, st.epoch_rewards, st.epoch_valid = [{"epoch": 1, "avg_reward": 1.5}], [0.5, 2.0], [True, False]
    st.archive = {(3, 2): (1.25, [0, 1, 3]), (4, 7): (2.5, [0, 1, 3, 4])}
    st.elites = Elites(3, 0.25, [(3.0, walk), (2.0, [0, 1, 0])])
    st.best_mi, st.best_path, st.seed = 3.0, list(walk), 11
    rng.random()
    ck = tmp_path / "st.pt"
    save_checkpoint(ck, st, problem, opts, rng, 12.5)
    other = np.random.default_rng(0)
    back = restore_state(load_checkpoint(ck), problem, opts, other, torch.device("cpu"), ck)
    assert other.bit_generator.state == rng.bit_generator.state
    for name in ("episodes", "env_steps", "updates", "update_credit", "best_mi", "best_path", "curve", "epoch_rewards",
                 "epoch_valid", "archive", "seed"):
        assert getattr(back, name) == getattr(st, name), name
    assert back.elapsed_s == 12.5 and back.elites is not None and back.elites.walks == st.elites.walks
    for a, b in ((back.qnet, st.qnet), (back.target, st.target)):
        assert all(torch.equal(x, y) for x, y in zip(a.state_dict().values(), b.state_dict().values(), strict=True))
    assert str(back.optim.state_dict()) == str(st.optim.state_dict())
    assert len(back.replay) == len(st.replay) and np.array_equal(back.replay.reward, st.replay.reward)


@pytest.mark.parametrize("bad, message", [({"exploration": "greedy"}, "exploration must be 'constrained' or 'naive'"),
                                          ({"episodes": 0}, r"episodes \(--episodes\) must be >= 1"),
                                          ({"init_replay": True}, "--init-replay needs --init-from"),
                                          ({"resume": "a.pt", "init_from": "b.pt"}, "give one")])
def test_rl_options_are_checked(bad, message):
    with pytest.raises(UserError, match=message):
        check_options(RLOptions(**{"episodes": 10, **bad}))
    check_options(RLOptions(episodes=1, exploration="naive", elite_until=0.0, go_explore_end=1.0))
