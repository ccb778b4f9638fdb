"""benchmarks/climbs.py: its climbs are the planner's, from the kept walks, and bad input is one line."""

import json

import numpy as np
import pytest

from robot_ipp.bench.paper import cpu_model
from robot_ipp.planners import Problem
from robot_ipp.planners.local_search import hill_climb
from robot_ipp.planners.rl import torch_cpu
from robot_ipp.reward import RewardModel
from tests.conftest import load_benchmark

climbs = load_benchmark("climbs")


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


def test_spread_replays_a_kept_runs_own_climb_exactly(area_two):
    """A polish_from=elites run's climb, replayed from the starts its cell keeps with the generator spawned
    from its seed (``rl.climb_generator``, as ``plan_rl`` spawns it), gives the run's kept answer: to the
    last digit on the kind of processor that planned it, to 1e-12 relative on an AVX-512 one (the same
    walk, its last bits rounded otherwise; checked on both): the offline climbs of ``--spread`` are the
    planner's own, with only the draws changed."""
    rows = climbs.kept_walks(climbs.SPREAD_WALKS, climbs.SPREAD_PATTERN)
    row = max(rows, key=lambda r: r["budget"] == 110 and r["end"] == 0 and r["seed"] == 0)
    if cpu_model() != row["cpu"]:
        pytest.skip(f"the kept climb ran on {row['cpu']}: numpy's kernels, and so a near-tie's order, differ by processor")
    own, others = climbs.replayed_climbs(RewardModel.for_world(area_two, "paper"), row, [])
    assert own == pytest.approx(row["mi"], rel=1e-12) and others == []
    if torch_cpu() == row["torch_cpu"]:  # the kind of processor that planned it: to the last digit
        assert own == row["mi"]
    note = climbs.replay_note(own, row["mi"])
    assert note.startswith("replays it exactly" if own == row["mi"] else "replays it to "), note
    assert row["polish"]["trials"] == 4000 and len(row["polish"]["start_walks"]) == 3  # the README's runs


@pytest.mark.parametrize("own,start", [(26.441332777723613, "replays it exactly"),
                                       (26.44133277772456, "replays it to 4e-14 (this processor"),  # seen on AVX-512
                                       (26.4402, "replay gives 26.4402, not the answer")])
def test_replay_note_tells_exact_from_rounding_from_another_walk(own, start):
    assert climbs.replay_note(own, 26.441332777723613).startswith(start)


def test_spread_prints_each_runs_replay_and_the_other_climbs(tmp_path, capsys):
    """``--spread`` on one kept run whose trials are cut to 120: the replay no longer gives the kept
    answer (which 4000 trials reached) and says so; the other climbs' range is printed, never below the
    best start (a climb keeps only gains), and here one of them rises above it and the other does not."""
    row = climbs.kept_walks(climbs.SPREAD_WALKS, climbs.SPREAD_PATTERN)[0]
    row["polish"]["trials"] = 120
    (tmp_path / "area_two-0-0-B100-rl-episodes10000-s0.json").write_text(json.dumps(row))
    climbs.main(["--spread", "--cells", str(tmp_path), "--seeds", "1", "2"])
    out = capsys.readouterr().out.splitlines()
    assert len(out) == 2 and out[0].startswith(f"<0,0,100> seed {row['seed']}: answer {row['mi']:.4f}, replay gives ")
    low, high = (float(x) for x in out[0].split("2 other climbs ")[1].split(" ")[0].split("-"))
    assert max(f for f, _ in row["polish"]["starts"]) <= low < high < row["mi"]
    assert out[1].startswith("1 runs: the other climbs' range averages ")


@pytest.mark.parametrize("argv,message", [(["--trials", "0"], "--trials must be >= 1"),
                                          (["--trials", "10", "--climbs", "20"], "each --climbs between 1 and --trials"),
                                          (["--cells", "/nonexistent"], "no kept walks match")])
def test_bad_input_is_one_line(capsys, argv, message):
    with pytest.raises(SystemExit) as exit_:
        climbs.main(argv)
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and message in err and len(err.strip().splitlines()) == 1


def test_spread_with_shifts_climbs_the_same_starts_with_each_shift(tmp_path, capsys, area_two):
    """``--spread --shifts 0 0.5``: for each run one replay, then the other climbs once per shift with
    the same generators, each what ``other_climbs`` gives (so shift 0 is the run's own moves, and
    0.5 differs); the last line gives each shift's mean over the runs; --shifts without --spread,
    or out of [0, 1], is one line."""
    row = climbs.kept_walks(climbs.SPREAD_WALKS, climbs.SPREAD_PATTERN)[1]  # the 100 m tour's seed 1
    assert climbs.own_rule(row).shift == 0.0 and (row["end"], row["budget"], row["seed"]) == (0, 100.0, 1)
    row["polish"]["trials"] = 90  # where shift 0.5 climbs elsewhere than 0 with these two generators
    (tmp_path / "area_two-0-0-B100-rl-episodes10000-s0.json").write_text(json.dumps(row))
    climbs.main(["--spread", "--cells", str(tmp_path), "--seeds", "1", "2", "--shifts", "0", "0.5"])
    out = capsys.readouterr().out.splitlines()
    assert len(out) == 5 and " other climbs with polish_shift=0 " in out[0] and " with polish_shift=0.5 " in out[1]
    model = RewardModel.for_world(area_two, "paper")
    for line, shift in zip(out[:2], (0.0, 0.5)):
        others = climbs.other_climbs(model, row, [1, 2], shift)
        assert f"{min(others):.4f}-{max(others):.4f} (mean {np.mean(others):.4f})" in line
    assert climbs.other_climbs(model, row, [1, 2], 0.0) == climbs.other_climbs(model, row, [1, 2])  # the run's own
    assert climbs.other_climbs(model, row, [1, 2], 0.5) != climbs.other_climbs(model, row, [1, 2], 0.0)
    assert out[3].startswith("mean of the other climbs over the runs: polish_shift=0 ")
    gap = np.mean(climbs.other_climbs(model, row, [1, 2], 0.5)) - np.mean(climbs.other_climbs(model, row, [1, 2], 0.0))
    assert out[4] == (f"polish_shift=0.5 against polish_shift=0: higher in {int(gap > 1e-9)} runs, lower in "
                      f"{int(gap < -1e-9)}, {gap:+.4f} nats on average")
    for bad in (["--shifts", "0.5"], ["--spread", "--shifts", "1.5"]):
        with pytest.raises(SystemExit) as e:
            climbs.main([*bad, "--cells", str(tmp_path)])
        assert e.value.code == 2 and "--shifts goes with --spread" in capsys.readouterr().err


def test_spread_with_rules_climbs_the_same_starts_with_each_rule(tmp_path, capsys, area_two):
    """``--spread --rules classic polish_anneal=0``: the other climbs once per rule with the same
    generators, each what ``other_climbs`` gives with that ``ClimbRule`` (``classic`` the climb before
    2026-12-24; ``polish_anneal=0`` the run's own rule without annealing); the summary gives each
    rule's mean and the runs where the second is above and below the first. Bad rules are one line."""
    from robot_ipp.planners.local_search import CLASSIC

    row = climbs.kept_walks(climbs.SPREAD_WALKS, climbs.SPREAD_PATTERN)[1]
    row["polish"]["trials"] = 90
    (tmp_path / "area_two-0-0-B100-rl-episodes10000-s0.json").write_text(json.dumps(row))
    climbs.main(["--spread", "--cells", str(tmp_path), "--seeds", "1", "2", "--rules", "classic", "polish_anneal=0"])
    out = capsys.readouterr().out.splitlines()
    assert len(out) == 5 and " other climbs with classic " in out[0] and " with polish_anneal=0 " in out[1]
    model = RewardModel.for_world(area_two, "paper")
    own = climbs.own_rule(row)
    assert own.fresh and own.distinct and own.anneal > 0  # the defaults' own rule
    rules = (CLASSIC, own._replace(anneal=0.0))
    means = []
    for line, rule in zip(out[:2], rules):
        others = climbs.other_climbs(model, row, [1, 2], rule=rule)
        means.append(np.mean(others))
        assert f"{min(others):.4f}-{max(others):.4f} (mean {np.mean(others):.4f})" in line
    assert out[3] == f"mean of the other climbs over the runs: classic {means[0]:.4f}, polish_anneal=0 {means[1]:.4f}"
    up = int(means[1] - means[0] > 1e-9)
    assert out[4] == (f"polish_anneal=0 against classic: higher in {up} runs, lower in {int(means[1] - means[0] < -1e-9)}, "
                      f"{means[1] - means[0]:+.4f} nats on average")
    for bad, message in ((["--rules", "classic"], "--rules goes with --spread"),
                         (["--spread", "--rules", "classic", "--shifts", "0"], "--rules goes with --spread"),
                         (["--spread", "--rules", "anneal=1"], "--rules takes 'classic' or key=value"),
                         (["--spread", "--rules", "polish_anneal=hot"], "polish_anneal takes a number"),
                         (["--spread", "--rules", "polish_anneal=null"], "polish_anneal takes a number"),
                         (["--spread", "--rules", "polish_anneal=true"], "polish_anneal takes a number"),
                         (["--spread", "--rules", "polish_fresh=no"], "polish_fresh takes true or false"),
                         (["--spread", "--rules", "polish_fresh=1"], "polish_fresh takes true or false"),
                         (["--spread", "--rules", "polish_anneal=-1"], "polish_anneal (--polish-anneal) must be >= 0")):
        with pytest.raises(SystemExit) as e:
            climbs.main([*bad, "--cells", str(tmp_path)])
        err = capsys.readouterr().err
        assert e.value.code == 2 and message in err and len(err.strip().splitlines()) == 1, err
