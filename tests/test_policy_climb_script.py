"""benchmarks/policy_climb.py: the MI it reads at k trials is that of a climb of k trials, and bad
input is one line."""


import numpy as np
import pytest

from robot_ipp.planners import Problem
from robot_ipp.planners.local_search import hill_climb
from robot_ipp.reward import RewardModel
from tests.conftest import load_benchmark

policy_climb = load_benchmark("policy_climb")


def test_mi_after_k_trials_equals_a_climb_of_k_trials(area_one):
    """One climb of T trials gives every point of the curve: its MI after k trials, read from the
    accepted steps, is the MI of a separate climb of k trials with the same generator (the first k
    trials draw the same)."""
    model = RewardModel.for_world(area_one, "paper")
    problem = Problem(model, 0, 26, 35.0)
    walk = [int(v) for v in area_one.shortest_path(0, 26)]
    long = hill_climb(problem, walk, np.random.default_rng(3), 150)
    assert long.steps, "the climb should find gains from the shortest walk"
    before = model.f(walk)
    for k in (0, 1, 20, 75, 150):
        short = hill_climb(problem, walk, np.random.default_rng(3), k)
        assert policy_climb.mi_after(long.steps, before, k) == pytest.approx(short.mi, abs=0, rel=0)


@pytest.mark.parametrize("argv, message", [
    ([], "no policy BENCH/policies/area_one-policy-B25-55-ep20000-s0.pt; run `robot-ipp bench policy"),
    (["--reference", "BENCH"], "--reference BENCH has no RL run of the current defaults for 10 of"),
    (["--workers", "0"], "--workers must be >= 1"),
    (["--at", "5000"], "--at must be trial counts from 0 to --trials (4000)"),
    (["--seeds", "1", "1"], "--seeds distinct non-negative integers"),
])
def test_bad_input_is_one_line_and_exit_2_before_any_climb(tmp_path, capsys, argv, message):
    """No policy in the folder, a reference without the RL runs, bad counts: one line, exit 2,
    before any bar or climb, and no figure written."""
    (tmp_path / "cells").mkdir()
    argv = [str(tmp_path) if a == "BENCH" else a for a in argv]
    with pytest.raises(SystemExit) as exit_:
        policy_climb.main(["--bench-policy", str(tmp_path), "--worlds", "area_one", "--png", str(tmp_path / "x.png"), *argv])
    rc = exit_.value.code
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and message.replace("BENCH", str(tmp_path)) in err[0], err
    assert not (tmp_path / "x.png").exists()
