"""benchmarks/climbs.py: its climbs are the planner's, from the kept walks, and bad input is one line."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from robot_ipp.planners import Problem
from robot_ipp.planners.local_search import hill_climb
from robot_ipp.reward import RewardModel

BENCH = Path(__file__).resolve().parent.parent / "benchmarks"
spec = importlib.util.spec_from_file_location("climbs", BENCH / "climbs.py")
climbs = importlib.util.module_from_spec(spec)
spec.loader.exec_module(climbs)


def test_split_climbs_are_hill_climbs_drawn_in_turn_from_one_generator(area_two):
    """k climbs of T/k from a kept walk: the best of k hill_climb calls sharing one generator (recomputed
    by hand), and never below the walk (a climb keeps only gains)."""
    rows = climbs.kept_walks(climbs.WALKS)
    assert len(rows) == 12  # ten configurations' seed 0, two of them seed 1 too (the README's figures)
    row = max(rows, key=lambda r: r["budget"] == 110 and r["end"] == 60 and r["seed"] == 0)
    model = RewardModel.for_world(area_two, "paper")
    got, _ = climbs.gains(model, [row], 60, 3, [7])
    problem, rng = Problem(model, row["start"], row["end"], row["budget"]), np.random.default_rng(7)
    by_hand = max(hill_climb(problem, row["path"], rng, 20).mi for _ in range(3))
    assert got == [pytest.approx(by_hand - row["mi"], abs=1e-12)] and got[0] >= 0.0
    assert by_hand > row["mi"]  # this walk rises within 60 trials (so the check has teeth)


@pytest.mark.parametrize("argv,message", [(["--trials", "0"], "--trials must be >= 1"),
                                          (["--trials", "10", "--climbs", "20"], "each --climbs between 1 and --trials"),
                                          (["--cells", "/nonexistent"], "no kept walks match")])
def test_bad_input_is_one_line(capsys, argv, message):
    with pytest.raises(SystemExit) as exit_:
        climbs.main(argv)
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and message in err and len(err.strip().splitlines()) == 1
