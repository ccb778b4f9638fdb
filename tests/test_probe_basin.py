"""benchmarks/probe_basin.py: the basin probe's log is the run's own, and the run is the planner's."""

import json

import numpy as np
import pytest

from robot_ipp.bench import paper
from robot_ipp.planners import Problem, check_answer, make_options, rl, run_planner
from robot_ipp.reward import RewardModel
from tests.conftest import BENCH, load_benchmark, v1

probe_basin = load_benchmark("probe_basin")

EPISODES = 40


@pytest.fixture(scope="module")
def model(area_two):
    return RewardModel.for_world(area_two, "paper")


def test_control_arm_is_the_plain_run_and_logs_true_values(model, tmp_path):
    """Wrapping the planner to log it changes nothing: same walk and MI as an unwrapped run of
    the seed; every logged walk's MI, recomputed by the direct formula, is the logged one; the
    planner's functions are restored afterwards."""
    before = (rl.new_state, rl.greedy_rollout, rl.TrainState.offer)
    log = tmp_path / "control.jsonl"
    res = probe_basin.probe("control", 3, log, EPISODES, model, options=v1())  # the options the kept logs ran with
    assert (rl.new_state, rl.greedy_rollout, rl.TrainState.offer) == before
    problem = Problem(model, probe_basin.START, probe_basin.END, probe_basin.BUDGET)
    plain = run_planner("rl", problem, np.random.default_rng(3), make_options("rl", episodes=EPISODES, **v1()))
    assert res.path == plain.path and res.mi == plain.mi
    rows = probe_basin.read_log(log)
    assert rows[-1]["kind"] == "result" and rows[-1]["path"] == res.path and rows[-1]["trained"] == EPISODES  # v1: no climb
    walks = [r for r in rows[:-1] if r["valid"]]
    assert sum(r["kind"] == "greedy" for r in rows) == EPISODES // 10  # one rollout per greedy_every
    assert walks and max(r["f"] for r in walks) == pytest.approx(res.mi, rel=1e-12)
    for r in walks:
        assert model.f_direct(r["path"]) == pytest.approx(r["f"], rel=1e-9)
    assert not log.with_name(log.name + ".part").exists()


def test_seeded_arm_starts_from_gas_walk(model, tmp_path):
    ga_mi, ga_path = max(probe_basin.kept_walk(p) for p in probe_basin.GA_CELLS)
    log = tmp_path / "seeded.jsonl"
    res = probe_basin.probe("seeded", 0, log, EPISODES, model, options=v1())
    assert res.mi >= ga_mi
    out = probe_basin.report(log)
    assert out["arm"] == "seeded" and out["greedy_rollouts"] == EPISODES // 10
    assert res.path == ga_path  # 40 episodes do not beat it
    assert out["final_dist_ga"] == 0.0 and out["final_first_found"] is None  # imported, not found


KEPT = sorted((BENCH / "runs" / "probe_basin").glob("*.jsonl.gz"))
"""the probe's logs quoted in the README (Benchmarks, "Why RL misses GA's basin")"""


def test_probe_logs_are_kept():
    arms = {p.name.split("-")[0] for p in KEPT}
    assert arms == {"control", "seeded"}
    names = {p.name for p in KEPT}  # the two control runs whose cells are kept, compared below
    tags = ["".join(f"-{k}{v:g}" if isinstance(v, float) else f"-{k}{v}" for k, v in sorted(opts.items()))
            for opts in (v1(), v1(imitate_elites=3))]  # the v1 defaults, and imitate_elites=3 on them
    assert {f"control{t}-s0.jsonl.gz" for t in tags} <= names
    cells = BENCH / "runs" / "rerun_amd_epyc" / "cells"
    for opts in tags:
        assert (cells / f"area_two-0-60-B120-rl-episodes10000{opts}-s0.json").exists()


@pytest.mark.parametrize("log", KEPT, ids=[p.stem for p in KEPT])
def test_each_kept_log_holds_true_walks(log, model):
    """The answer is a valid walk of its recorded MI, and so are 10 logged walks drawn at random
    (by the direct formula); a control run is the kept RL run of its seed on the machine it ran on."""
    rows = probe_basin.read_log(log)
    result = rows[-1]
    tag = "".join(f"-{k}{v:g}" if isinstance(v, float) else f"-{k}{v}" for k, v in sorted(result.get("options", {}).items()))
    assert result["kind"] == "result" and log.name == f"{result['arm']}{tag}-s{result['seed']}.jsonl.gz"
    problem = Problem(model, probe_basin.START, probe_basin.END, probe_basin.BUDGET)
    check_answer(problem, result["path"])
    assert model.f_direct(result["path"]) == pytest.approx(result["f"], rel=1e-9)
    walks = [r for r in rows[:-1] if r["valid"]]
    for i in np.random.default_rng(0).choice(len(walks), 10, replace=False):
        assert model.f_direct(walks[i]["path"]) == pytest.approx(walks[i]["f"], rel=1e-9)
    if result["arm"] == "control":
        cell = {"world": "area_two", "start": 0, "end": 60, "budget": 120.0, "planner": "rl", "seed": result["seed"],
                "options": {"episodes": 10000, **result.get("options", {})}}
        kept = BENCH / "runs" / "rerun_amd_epyc" / "cells" / f"{paper.cell_id(cell)}.json"
        if kept.exists():
            row = json.loads(kept.read_text())
            assert (row["path"], row["mi"]) == (result["path"], result["f"])


def test_the_readmes_findings_follow_from_the_kept_logs():
    """What the README says the probe found: without help, under 1 % of a run's valid walks come
    within Jaccard 0.2 of GA's basin, none scores as well as the run's answer and at most one
    beats the run's best walk of its moment; started from GA's walk, every seed ends above it
    and its greedy rollouts stay near the basin."""
    ga_mi = max(probe_basin.kept_walk(p)[0] for p in probe_basin.GA_CELLS)
    for log in KEPT:
        out = probe_basin.report(log)
        near = sum(b["near"] for b in out["blocks"])
        if out["options"] != v1():
            continue  # imitate_elites=3 and the returns: see the next tests
        if out["arm"] == "control":
            assert near < 0.01 * out["episodes_logged"]
            assert out["episode"]["best_f_within"]["0.2"] < out["final"] < ga_mi
            assert len(out["near_above_incumbent"]) <= 1
        else:
            assert out["final"] > ga_mi
            assert out["greedy_second_half"]["median_dist_ga"] < 0.2


def test_diverse_self_imitation_drops_gas_basin_before_refining_it():
    """The README's finding on ``imitate_elites=3``: a walk near GA's basin is among the imitated
    basins at times, but never better than 29, and the run ends below GA's best."""
    ga_mi = max(probe_basin.kept_walk(p)[0] for p in probe_basin.GA_CELLS)
    logs = [p for p in KEPT if probe_basin.report(p)["options"] == v1(imitate_elites=3)]
    assert len(logs) == 2
    for log in logs:
        out = probe_basin.report(log)
        assert out["elites"]["with_one_near_ga"] > 0 and out["elites"]["best_near"] < 29.0
        assert out["final"] < ga_mi


def test_returns_to_runner_up_basins_reach_gas_basin_in_one_of_two_seeds(model):
    """The README's finding on ``go_explore_from="elites"`` (with imitate_elites=3, go_explore=2):
    seed 0 holds a walk within 0.2 of GA's basin among the imitated basins for most of the run and
    ends there, below GA's mean until polished (the planner's own polish stream: above GA's mean
    within 200 trials); seed 1 ends in RL's usual basin."""
    from robot_ipp.planners.local_search import hill_climb

    returns = v1(imitate_elites=3, go_explore=2, go_explore_from="elites", go_explore_min_steps=25)  # as relabelled
    logs = {p.name: p for p in KEPT if probe_basin.read_log(p)[-1]["options"] == returns}
    assert len(logs) == 2
    ga_cells = [probe_basin.CELLS / f"area_two-0-60-B120-ga-generations100-s{s}.json" for s in range(5)]
    ga_mean = float(np.mean([probe_basin.kept_walk(p)[0] for p in ga_cells]))
    assert round(ga_mean, 4) == 29.9983  # the README table's GA mean there (5 seeds)
    problem = Problem(model, probe_basin.START, probe_basin.END, probe_basin.BUDGET)
    for seed, inside in ((0, True), (1, False)):
        log = logs[f"control-polish_frombest-polish_share0-s{seed}.jsonl.gz"]
        out = probe_basin.report(log)
        assert out["options"] == returns
        assert (out["final_dist_ga"] < probe_basin.NEAR) is inside
        assert out["final"] < ga_mean
        if inside:
            assert out["elites"]["with_one_near_ga"] > 0.9 * out["elites"]["snapshots"]
            final = probe_basin.read_log(log)[-1]["path"]
            climb = hill_climb(problem, final, np.random.default_rng(seed).spawn(1)[0], 200)
            assert climb.mi > ga_mean


@pytest.mark.parametrize("content, expected", [
    (None, "probe_basin: [Errno 2] No such file or directory"),
    ("not json\n", "probe_basin: not a probe's log (JSONDecodeError"),
    ('{"kind": "episode"}\n', "probe_basin: not a probe's log (KeyError"),
])
def test_report_of_a_bad_log_is_one_line_and_exit_2(tmp_path, capsys, content, expected):
    log = tmp_path / "log.jsonl"
    if content is not None:
        log.write_text(content)
    with pytest.raises(SystemExit) as e:
        probe_basin.main(["report", str(log)])
    err = capsys.readouterr().err
    assert e.value.code == 2 and err.startswith(expected) and err.count("\n") == 1, err


def test_run_with_an_unknown_option_or_interrupted_is_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.syspath_prepend(str(BENCH))  # as when the script runs: it imports rl_variants beside it
    log = tmp_path / "run.jsonl"
    with pytest.raises(SystemExit) as e:
        probe_basin.main(["run", "--arm", "control", "--log", str(log), "--set", "gox=1"])
    err = capsys.readouterr().err
    assert e.value.code == 2 and err.startswith("probe_basin: ") and "gox" in err and err.count("\n") == 1, err
    assert not log.exists()

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(probe_basin, "cmd_run", interrupted)
    with pytest.raises(SystemExit) as e:
        probe_basin.main(["run", "--arm", "control", "--log", str(log)])
    assert e.value.code == 130
    assert capsys.readouterr().err == "probe_basin: interrupted; the run's log is left as LOG.part\n"
