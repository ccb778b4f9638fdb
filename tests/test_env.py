import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from robot_ipp.env import IPPEnv
from robot_ipp.errors import UserError
from robot_ipp.reward import RewardModel


@pytest.fixture(scope="module")
def model(area_one):
    return RewardModel.for_world(area_one, "paper")


def test_passes_gymnasium_env_checker(model):
    env = IPPEnv(model, 0, 26, 30.0)
    check_env(env, skip_render_check=True)


def test_masks(model, area_one):
    env = IPPEnv(model, 0, 26, 22.5)
    _, info = env.reset()
    assert np.flatnonzero(info["action_mask"]).tolist() == area_one.neighbours[0] == [1, 2]
    # budget 22.5 = shortest (20) + 2.5: both neighbours of 0 are still valid
    assert np.flatnonzero(info["valid_mask"]).tolist() == [1, 2]
    _, _, _, _, info = env.step(1)
    assert info["valid_mask"][0] == 0 and info["action_mask"][0] == 1  # back to 0 would leave 17.5 < 20 m
    _, _, done, _, info = env.step(0)
    assert done and not info["valid"]
    _, info = env.reset()
    env.step(2)
    _, _, _, _, info = env.step(5)  # on a shortest path: 17.5 - 2.5 left, valid moves keep to shortest paths
    valid = np.flatnonzero(info["valid_mask"]).tolist()
    assert all(area_one.shortest[a, 26] + 2.5 <= env.remaining + 1e-9 for a in valid)
    assert set(valid) <= set(np.flatnonzero(info["action_mask"]).tolist())


def test_valid_episode_rewards_sum_to_f_minus_f_start(model, area_one):
    env = IPPEnv(model, 0, 0, 20.0)
    _, info = env.reset()
    f0 = info["f"]
    total = 0.0
    for a in (1, 3, 4, 7, 6, 5, 2, 0):
        _, r, done, trunc, info = env.step(a)
        total += r
        assert not trunc
    assert done and info["valid"]
    f = model.f_direct([0, 1, 3, 4, 7, 6, 5, 2, 0])
    assert total == pytest.approx(f - f0, rel=1e-9)
    assert f0 == pytest.approx(model.f_direct([0]), rel=1e-9)


@pytest.mark.parametrize("bad", ["over_budget", "not_a_neighbour"])
def test_invalid_episode_rewards_sum_to_zero(model, bad):
    env = IPPEnv(model, 0, 0, 10.0)
    env.reset()
    total = sum(env.step(a)[1] for a in (2, 5))  # 5 m out: exactly 5 m left to get home
    assert total > 0
    path_before = list(env.path)
    a = 6 if bad == "over_budget" else 20  # 6 leaves 2.5 m with 7.5 m home; 20 is no neighbour of 5
    _, r, done, _, info = env.step(a)
    assert done and not info["valid"]
    assert total + r == pytest.approx(0.0, abs=1e-12)
    assert env.path == path_before  # s' = s
    with pytest.raises(RuntimeError, match="reset"):
        env.step(0)


def test_no_path_is_one_clear_error(model):
    with pytest.raises(UserError, match="shortest is 20 m"):
        IPPEnv(model, 0, 26, 15.0)
    with pytest.raises(UserError, match="not in world"):
        IPPEnv(model, 0, 99, 50.0)


def test_reset_options_retarget_the_environment(model, area_one):
    env = IPPEnv(model, 0, 0, 20.0)
    obs, info = env.reset(options={"end": 26, "budget": 31.0})
    assert (env.end, env.budget) == (26, 31.0) and env.observation_space.contains(obs)
    assert obs["path"].shape == (env.max_len,) and env.max_len > IPPEnv(env.model, 0, 0, 20.0).max_len
    sp = area_one.shortest
    assert all(area_one.edge_length[(0, a)] + sp[a, 26] <= 31.0 for a in env.valid_actions())
    with pytest.raises(UserError, match="no path from 0 to 26"):
        env.reset(options={"end": 26, "budget": 5.0})


def test_a_budget_of_more_samples_than_the_gp_can_hold_is_one_line(area_one):
    """B / d + 1 samples at most MAX_WALK_SAMPLES: the largest budget allowed passes, a larger one
    (a typo of 1e6 m, say) is refused before any planner allocates its matrices."""
    from robot_ipp.env import MAX_WALK_SAMPLES, check_problem

    most = (MAX_WALK_SAMPLES - 1) * area_one.sample_interval
    check_problem(area_one, 0, 0, most)
    with pytest.raises(UserError, match=f"the most is {MAX_WALK_SAMPLES}, so it can be at most {most:g} m"):
        check_problem(area_one, 0, 0, most + area_one.sample_interval)
    # B / d overflows to inf: the line names the limit, not "up to inf samples"
    with pytest.raises(UserError, match=r"^a budget of 1e\+308 m is more than 10000 samples at d = 0.5 m; the most is"):
        check_problem(area_one, 0, 0, 1e308)


def test_the_observation_carries_the_walk_and_the_budget_left(area_two):
    """obs["path"] is P padded with -1 and obs["remaining"] is B minus the length walked, step by
    step; max_len is floor(B / shortest edge) + 1, so a walk of area_two's 1.5 m edges only (its
    shortest; the longest is 6 m) still fits the observation."""
    env = IPPEnv(RewardModel.for_world(area_two, "paper"), 14, 48, 6.0)
    assert area_two.lengths.min() == 1.5 and area_two.lengths.max() == 6.0
    assert env.max_len == 5  # floor(6 / 1.5) + 1, not floor(6 / 6) + 1
    obs, _ = env.reset()
    assert obs["path"].tolist() == [14, -1, -1, -1, -1] and obs["remaining"].tolist() == [6.0]
    walk, spent = [14], 0.0
    for a in (31, 14, 31, 48):  # four 1.5 m steps: five vertices, the budget spent exactly
        obs, _, done, _, info = env.step(a)
        spent += area_two.edge_length[(walk[-1], a)]
        walk.append(a)
        assert obs["path"].tolist() == walk + [-1] * (5 - len(walk))
        assert obs["remaining"][0] == pytest.approx(6.0 - spent, abs=1e-12)
    assert done and info["valid"] and spent == 6.0
