"""One policy for many configurations (issue 6): the conditioned Q-network, its training, zero-shot
planning and fine-tuning from it."""

import json

import numpy as np
import pytest
import torch

from robot_ipp.cli import main
from robot_ipp.env import BUDGET_EPS, IPPEnv
from robot_ipp.errors import UserError
from robot_ipp.planners import Problem, check_answer, make_options, rl, run_planner
from robot_ipp.planners.policy import ConfigSpace, EnvPool, train_policy
from robot_ipp.reward import RewardModel


@pytest.fixture(scope="module")
def model(area_one):
    return RewardModel.for_world(area_one, "paper")


@pytest.fixture(scope="module")
def policy(model, tmp_path_factory):
    """A short policy run (300 episodes) on <any v_s, any v_t, B in [20, 40]>."""
    out = tmp_path_factory.mktemp("policy") / "policy.pt"
    res = train_policy(model, ConfigSpace(20.0, 40.0), rl.RLOptions(episodes=300), np.random.default_rng(0), str(out),
                       eval_every=100, n_eval=5)
    return out, res


def cond_net(model, seed=0):
    w = model.world
    problem = Problem(model, 0, 0, 30.0)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return rl.CondQNet(rl.normalised_coords(problem), torch.tensor(w.adjacency, dtype=torch.float32),
                           torch.tensor(w.shortest, dtype=torch.float32), 40.0, hidden=16, embed=8)


def test_conditioned_network_shape_and_step_by_step_equals_full_sequence(model):
    net = cond_net(model)
    n = model.world.n_vertices
    seq = torch.tensor([[0, 1, 3, 4, 3], [5, 6, 12, 6, -1]])
    end, budget = torch.tensor([0, 26]), torch.tensor([30.0, 22.5])
    full = net(seq, end, budget)
    assert full.shape == (2, 5, n)
    q, state = net.step(seq[:, 0], None, end, budget)
    steps = [q]
    for t in range(1, 4):
        q, state = net.step(seq[:, t], state)
        steps.append(q)
    assert torch.allclose(torch.stack(steps, dim=1), full[:, :4], atol=1e-5)
    # the visit counts carried in the state: vertex 3 twice in row 0 after step 5
    _, state = net.step(seq[:1, 4], rl.select_state(state, torch.tensor([0])))
    assert state[-1][0, 3].item() == 2.0 and state[-1][0, 0].item() == 1.0
    # another v_t or B changes the Q-values: the network is conditioned on them
    assert not torch.allclose(net(seq, torch.tensor([26, 0]), budget), full)
    assert not torch.allclose(net(seq, end, budget + 5.0), full)
    with pytest.raises(ValueError, match="v_t and B"):
        net(seq)


def test_conditioned_features_are_terminal_remaining_budget_and_slack(model):
    net = cond_net(model)
    w = model.world
    walk, end, b = [0, 1, 3, 4], 26, 30.0
    spent = torch.tensor([[w.check_path(walk[: i + 1]) for i in range(len(walk))]], dtype=torch.float32)
    f = net._features(torch.tensor([walk]), spent, torch.tensor([end]), torch.tensor([b]))[0]
    assert torch.allclose(f[:, :2], net.coords[walk]) and torch.allclose(f[:, 2:4], net.coords[[end] * 4])
    rem = (b - spent[0]) / 40.0
    assert torch.allclose(f[:, 4], rem)
    assert torch.allclose(f[:, 5], rem - torch.tensor(w.shortest[walk, end], dtype=torch.float32) / 40.0)


def test_masks_and_zero_shot_walks_are_valid_for_any_configuration(model):
    """For random <v_s, v_t, B>: Q_m keeps the argmax on neighbours, and the zero-shot rollout
    (argmax within A') is a valid walk within budget, even from an untrained network."""
    net = cond_net(model, seed=3)
    w = model.world
    opts = rl.RLOptions()
    mask = rl.neighbour_mask(Problem(model, 0, 0, 30.0), opts)
    rng = np.random.default_rng(1)
    space = ConfigSpace(8.0, 45.0, tour_frac=0.3)
    pool = EnvPool(model)
    for _ in range(40):
        s, t, b = space.draw(w, rng)
        assert w.shortest[s, t] <= b + BUDGET_EPS
        env = IPPEnv(model, s, t, b)
        q, _ = net.step(torch.tensor([s]), None, *rl.config_tensors([env], "cpu"))
        assert q.shape == (1, w.n_vertices)
        assert int((q[0].detach().numpy() + mask[s]).argmax()) in w.neighbours[s]
        valid, f, path = rl.greedy_rollout(env, net, mask, "cpu", constrained=True)
        assert valid and path[0] == s and path[-1] == t
        check_answer(Problem(model, s, t, b), path)
        assert f == pytest.approx(model.f(path), rel=1e-9)
        # a pooled environment re-targeted by reset(options=...) plays the same configuration
        (penv,) = pool.take([(s, t, b)])
        assert (penv.start, penv.end, penv.budget) == (s, t, b) and penv.path == [s]


def test_config_space_draws_and_refusals(area_one):
    rng = np.random.default_rng(0)
    draws = [ConfigSpace(20.0, 40.0, starts=(0, 5), tour_frac=0.5).draw(area_one, rng) for _ in range(400)]
    assert {s for s, _, _ in draws} == {0, 5}
    assert 0.4 < np.mean([s == t for s, t, _ in draws]) < 0.6
    assert all(20.0 <= b <= 40.0 and area_one.shortest[s, t] <= b for s, t, b in draws)
    for space, msg in ((ConfigSpace(40.0, 20.0), "budgets must be"), (ConfigSpace(10, 20, starts=(99,)), "--starts"),
                       (ConfigSpace(10, 20, tour_frac=1.5), "--tour-frac"),
                       (ConfigSpace(4000, 5100), r"--budgets HI 5100 m is up to 1.02e\+04 samples .* at most 4999.5 m"),
                       (ConfigSpace(1.0, 1.5, starts=(0,), ends=(26,), tour_frac=0.0), "raise the budgets")):
        with pytest.raises(UserError, match=msg):
            space.check(area_one)


def test_config_space_draws_only_reachable_configurations_at_its_tour_rate_and_contains_them(area_one, model):
    """A draw is a tour with probability tour_frac, else a v_t other than v_s; a draw whose v_t is
    beyond B is drawn again (so on small budgets only near ends come out, but every one that
    fits does); contains() holds for tours whatever ``ends`` are, and for B in [LO, HI] only."""
    rng = np.random.default_rng(1)
    assert area_one.shortest.max() <= 25.0  # every end within reach: no redraws, the rate as drawn
    tours = np.mean([s == t for s, t, _ in (ConfigSpace(25.0, 40.0, tour_frac=0.2).draw(area_one, rng)
                                            for _ in range(1000))])
    assert 0.17 < tours < 0.23  # 0.2 +- 2.4 binomial standard deviations
    space = ConfigSpace(5.0, 10.0, starts=(0,), tour_frac=0.2)
    draws = [space.draw(area_one, rng) for _ in range(1000)]
    ends = {t for s, t, _ in draws if t != s}
    assert all(area_one.shortest[s, t] <= b + 1e-9 for s, t, b in draws)
    near = {v for v in range(area_one.n_vertices) if 0 < area_one.shortest[0, v] <= 7.5}
    assert near <= ends <= {v for v in range(area_one.n_vertices) if 0 < area_one.shortest[0, v] <= 10.0}
    assert ends != set(range(1, area_one.n_vertices))  # some ends are out of reach: the redraw was needed
    never = ConfigSpace(5.0, 10.0, starts=(0,), tour_frac=0.0)
    assert all(t != s for s, t, _ in (never.draw(area_one, rng) for _ in range(200)))
    space = ConfigSpace(20.0, 30.0, starts=(0, 5), ends=(26, 2))
    assert space.contains(Problem(model, 5, 5, 25.0)) and space.contains(Problem(model, 0, 26, 20.0))
    assert not space.contains(Problem(model, 0, 2, 19.0)) and not space.contains(Problem(model, 0, 26, 31.0))
    assert not space.contains(Problem(model, 1, 26, 25.0)) and not space.contains(Problem(model, 0, 25, 25.0))


def test_policy_training_is_deterministic_and_learns(model, policy, tmp_path):
    out, res = policy
    assert res.episodes == 300 and not res.interrupted
    assert [e["episodes"] for e in res.evals] == [0, 100, 200, 300]
    # the zero-shot MI on the validation configurations rises from the untrained network's (14.8 -> 16.3 here)
    assert res.evals[-1]["mean_mi"] > res.evals[0]["mean_mi"] + 0.5
    blob = rl.load_checkpoint(out)
    assert blob["problem"] is None and blob["network"]["conditioned"] and blob["network"]["budget_scale"] == 40.0
    assert len(blob["policy"]["validation"]) == 5
    again = train_policy(model, ConfigSpace(20.0, 40.0), rl.RLOptions(episodes=300), np.random.default_rng(0),
                         str(tmp_path / "again.pt"), eval_every=100, n_eval=5)
    assert [e["mean_mi"] for e in again.evals] == [e["mean_mi"] for e in res.evals]
    # transitions of many configurations are in the replay, each with its own v_t and B
    rep = rl.checkpoint_replay(blob)
    assert len(np.unique(rep.budget[: len(rep)])) > 20 and len(np.unique(rep.end[: len(rep)])) > 5


def test_zero_shot_and_fine_tuning_from_a_policy(model, policy):
    out, _ = policy
    problem = Problem(model, 0, 26, 33.0)
    zs = run_planner("policy", problem, np.random.default_rng(0), make_options("policy", init_from=str(out)))
    assert zs.episodes == 0 and zs.extra["in_training_space"] and zs.mi == pytest.approx(model.f(zs.path), rel=1e-9)
    assert not run_planner("policy", Problem(model, 0, 26, 45.0), np.random.default_rng(0),
                           make_options("policy", init_from=str(out))).extra["in_training_space"]
    ft = run_planner("rl", problem, np.random.default_rng(0), make_options("rl", episodes=40, init_from=str(out)))
    assert ft.mi >= zs.mi - 1e-12  # fine-tuning starts from the policy's own walk
    st, opts = rl.init_state(problem, make_options("rl", init_from=str(out)), np.random.default_rng(0), "cpu", 40)
    assert isinstance(st.qnet, rl.CondQNet) and opts.conditioned
    assert torch.equal(st.qnet.head.weight, rl.load_checkpoint(out)["qnet"]["head.weight"])


def test_zero_shot_with_a_climb_is_the_rollout_then_hill_climb(model, policy):
    """--polish N on the policy planner: the zero-shot walk, then exactly ``hill_climb`` from it
    with the run's generator (the rollout draws nothing), so the same seed gives the same walk;
    never below the rollout, a valid answer, scored by the reward model. Without it, the rollout
    as before. A stop between trials marks the run interrupted and counts the trials run."""
    from robot_ipp.planners.local_search import hill_climb

    out, _ = policy
    problem = Problem(model, 0, 26, 33.0)
    zs = run_planner("policy", problem, np.random.default_rng(0), make_options("policy", init_from=str(out)))
    assert zs.effort == 1 and "polish" not in zs.extra
    opts = make_options("policy", init_from=str(out), polish=300)
    res = run_planner("policy", problem, np.random.default_rng(7), opts)
    oracle = hill_climb(problem, zs.path, np.random.default_rng(7), 300)
    assert res.path == oracle.path and res.mi == oracle.mi and res.extra["polish"]["steps"] == oracle.steps
    assert res.mi >= zs.mi and res.extra["polish"] == {"trials": 300, "mi_before": zs.mi, "steps": oracle.steps}
    assert res.mi == pytest.approx(model.f(res.path), rel=1e-12) and res.effort == 301 and not res.extra["interrupted"]
    check_answer(problem, res.path)
    again = run_planner("policy", problem, np.random.default_rng(7), opts)
    assert again.path == res.path and again.mi == res.mi
    asked = []
    stop = make_options("policy", init_from=str(out), polish=300, stop=lambda: asked.append(1) or len(asked) > 40)
    cut = run_planner("policy", problem, np.random.default_rng(7), stop)
    assert cut.extra["interrupted"] and cut.extra["polish"]["trials"] == 40 and cut.effort == 41
    with pytest.raises(UserError, match=r"polish \(--polish\) must be an integer >= 0"):
        run_planner("policy", problem, np.random.default_rng(0), make_options("policy", init_from=str(out), polish=-1))


def test_policy_checkpoint_refusals(model, policy, tmp_path):
    out, _ = policy
    with pytest.raises(UserError, match="is a policy"):
        run_planner("rl", Problem(model, 0, 0, 30.0), np.random.default_rng(0), make_options("rl", resume=str(out)))
    single = tmp_path / "single.pt"
    run_planner("rl", Problem(model, 0, 0, 20.0), np.random.default_rng(0), make_options("rl", episodes=10, checkpoint=str(single)))
    with pytest.raises(UserError, match="not a policy"):
        run_planner("policy", Problem(model, 0, 0, 30.0), np.random.default_rng(0), make_options("policy", init_from=str(single)))
    blob = rl.load_checkpoint(out)
    torch.save(dict(blob, world={**blob["world"], "name": "area_two", "fingerprint": "0" * 16}), tmp_path / "other.pt")
    with pytest.raises(UserError, match="belongs to world area_two"):
        run_planner("policy", Problem(model, 0, 0, 30.0), np.random.default_rng(0),
                    make_options("policy", init_from=str(tmp_path / "other.pt")))


def test_policy_cli_train_plan_and_bad_input(tmp_path, capsys):
    out = tmp_path / "p.pt"
    assert main(["policy", "train", "--world", "area_one", "--budgets", "20", "35", "--episodes", "60", "--eval-every", "30",
                 "--out", str(out), "--quiet"]) == 0
    assert "zero-shot mean MI" in capsys.readouterr().out
    evals = json.loads((tmp_path / "p.evals.json").read_text())
    assert [e["episodes"] for e in evals["evals"]] == [0, 30, 60] and (tmp_path / "p.evals.png").stat().st_size > 1000
    assert main(["plan", "--world", "area_one", "--start", "0", "--end", "26", "--budget", "30", "--planner", "policy",
                 "--init-from", str(out), "--json", "--quiet"]) == 0
    plan = json.loads(capsys.readouterr().out)
    assert plan["planner"] == "policy" and plan["path"][0] == 0 and plan["path"][-1] == 26 and plan["cost"] <= 30 + 1e-9
    assert main(["plan", "--world", "area_one", "--start", "0", "--end", "26", "--budget", "30", "--planner", "policy",
                 "--init-from", str(out), "--polish", "50", "--json", "--quiet"]) == 0
    climbed = json.loads(capsys.readouterr().out)
    assert climbed["polish"]["trials"] == 50 and climbed["polish"]["mi_before"] == plan["mi"] <= climbed["mi"]
    assert climbed["effort"] == 51 and climbed["climb_s"] >= 0
    for argv, msg in ((["policy", "train", "--world", "area_one", "--budgets", "30", "20", "--out", str(out)], "budgets must"),
                      (["policy", "train", "--world", "area_one", "--budgets", "20", "30", "--ends", "0,x", "--out", str(out)],
                       "comma-separated"),
                      (["policy", "train", "--world", "area_one", "--budgets", "20", "30", "--episodes", "0", "--out", str(out)],
                       "episodes (--episodes) must be >= 1, got 0"),  # not the default 20000
                      (["policy", "train", "--world", "area_one", "--budgets", "20", "30", "--eval-every", "0", "--out", str(out)],
                       "--eval-every must be an integer >= 1"),
                      (["plan", "--world", "area_one", "--start", "0", "--end", "0", "--budget", "30", "--planner", "policy"],
                       "needs --init-from")):
        trained = out.read_bytes()
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and msg in err[0]
        assert out.read_bytes() == trained  # the policy already there is left as it was


def test_policy_training_ctrl_c_keeps_a_usable_policy(tmp_path):
    """SIGINT while training: the checkpoint is written at the next round, exit 130, and the
    policy so far plans."""
    import signal
    import subprocess
    import sys
    import time

    from tests.conftest import REPO

    out, log = tmp_path / "p.pt", tmp_path / "stderr.txt"
    with log.open("w") as fh:
        proc = subprocess.Popen([sys.executable, "-m", "robot_ipp.cli", "policy", "train", "--world", "area_one",
                                 "--budgets", "20", "40", "--episodes", "100000", "--out", str(out)], cwd=REPO, stderr=fh)
        deadline = time.time() + 120  # until the progress bar shows the first rounds
        while time.time() < deadline and proc.poll() is None and "zero_shot_mi" not in log.read_text():
            time.sleep(0.2)
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=60)
    err = log.read_text()
    assert proc.returncode == 130, err
    assert "the policy so far is in" in err and "Traceback" not in err
    blob = rl.load_checkpoint(out)
    assert 0 < blob["counters"]["episodes"] < 100000
    assert main(["plan", "--world", "area_one", "--start", "0", "--end", "0", "--budget", "30", "--planner", "policy",
                 "--init-from", str(out), "--quiet"]) == 0
