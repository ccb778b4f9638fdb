"""benchmarks/policy_climb.py: the MI it reads at k trials is that of a climb of k trials, and bad
input is one line."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from robot_ipp.planners import Problem
from robot_ipp.planners.local_search import hill_climb
from robot_ipp.reward import RewardModel

BENCH = Path(__file__).resolve().parent.parent / "benchmarks"
spec = importlib.util.spec_from_file_location("policy_climb", BENCH / "policy_climb.py")
policy_climb = importlib.util.module_from_spec(spec)
spec.loader.exec_module(policy_climb)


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


def test_no_policy_is_one_line_and_exit_2(tmp_path, capsys):
    assert policy_climb.main(["--policies", str(tmp_path), "--worlds", "area_one", "--png", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no policy of area_one" in err[0] and not (tmp_path / "x.png").exists()
