"""`robot-ipp bench transfer` (Figs. 10-12) and `robot-ipp bench policy` (one policy, 20 configurations)."""

import csv
import json
from dataclasses import replace

import pytest

from robot_ipp.bench import paper, transfer
from robot_ipp.bench import policy as policy_bench
from robot_ipp.cli import main


def test_spread_vertices_run_near_to_far_and_respect_feasibility(area_one):
    sp = area_one.shortest
    picks = transfer.spread_vertices(area_one, 26, {0, 26}, 3, lambda v: sp[0, v] <= 50)
    assert len(picks) == 3 and not {0, 26} & set(picks)
    d = [sp[26, v] for v in picks]
    assert d == sorted(d) and d[0] < d[-1]
    assert transfer.spread_vertices(area_one, 26, {0, 26}, 2, lambda v: False) == []
    assert all(sp[v, 26] <= 12 for v in transfer.spread_vertices(area_one, 0, {0, 26}, 3, lambda v: sp[v, 26] <= 12))


def test_full_profile_cells_are_the_papers_three_experiments(tmp_path):
    bases, targets = transfer.make_cells(transfer.PROFILES["full"], transfer.WORLDS, 0, tmp_path)
    assert [(b["world"], b["start"], b["end"], b["budget"]) for b in bases] == [
        ("area_one", 0, 0, 50.0), ("area_one", 0, 26, 50.0), ("area_two", 0, 0, 140.0), ("area_two", 0, 60, 140.0)]
    one = [t for t in targets if t["world"] == "area_one"]
    assert sorted({t["budget"] for t in one if t["role"] == "budget"}) == [30.0, 35.0, 40.0, 45.0]
    assert len({t["end"] for t in one if t["role"] == "terminal"}) == 3 and len({t["start"] for t in one if t["role"] == "start"}) == 3
    assert sorted({t["budget"] for t in targets if t["world"] == "area_two" and t["role"] == "budget"}) == [100.0, 110.0, 120.0, 130.0]
    # each target twice, with the same seed and episodes; the fine-tuned one starts from its base
    for t in targets:
        twin = [u for u in targets if u is not t and all(u[k] == t[k] for k in ("world", "role", "start", "end", "budget"))]
        assert len(twin) == 1 and twin[0]["options"] == t["options"] and {t["init"], twin[0]["init"]} == {"random", "fine-tune"}
        if t["init"] == "fine-tune":
            base = next(b for b in bases if transfer.transfer_id(b) == t["base"])
            assert t["_init_from"] == base["_checkpoint"] and (base["end"] == 0) == (t["role"] == "budget")
    ids = [transfer.transfer_id(c) for c in bases + targets]
    assert len(set(ids)) == len(ids)
    # the runs are of v1's search (no climb to cut the learning curves), and their fingerprints say so
    from robot_ipp.planners import options_fingerprint
    from robot_ipp.planners.rl import RLOptions

    assert transfer.search_options() == RLOptions.V1
    assert all(c["defaults"] == options_fingerprint("rl", **c["options"], **RLOptions.V1) for c in bases + targets)


def _curve(values):
    return [{"epoch": i + 1, "episodes": 50 * (i + 1), "avg_reward": a, "best_mi": b, "valid_frac": 1.0, "epsilon": 0.1}
            for i, (a, b) in enumerate(values)]


def test_pair_summary_episodes_to_95_percent_and_verdicts():
    cfg = {"world": "area_one", "role": "budget", "start": 0, "end": 0, "budget": 30.0}
    rows = [{**cfg, "init": "random", "mi": 20.0, "curve": _curve([(10, 18), (15, 19.9), (19.1, 20)])},
            {**cfg, "init": "fine-tune", "mi": 19.5, "curve": _curve([(19.0, 19.5), (19.2, 19.5), (19.3, 19.5)])},
            {**cfg, "role": "start", "start": 5, "init": "random", "mi": 20.0, "curve": _curve([(19.5, 20)])},
            {**cfg, "role": "start", "start": 5, "init": "fine-tune", "mi": 20.0, "curve": _curve([(10, 20), (18, 20)])}]
    lines = transfer.pair_summary(rows)
    assert [ln["experiment"] for ln in lines] == ["budget", "start"]
    b = lines[0]
    assert b["best"] == 20.0
    assert b["random"]["reward95"] == 150 and b["fine-tune"]["reward95"] == 50  # 95 % of 20 = 19
    assert b["random"]["best99"] == 100 and b["fine-tune"]["best99"] is None  # 99 % of 20 = 19.8
    assert transfer.verdict(b) == "helps" and transfer.verdict(lines[1]) == "hurts"
    md = transfer.markdown(lines, transfer.PROFILES["quick"], {"machine": "m", "wall_s": 60, "invocations": 1})
    assert "**Transfer helps in 1 of 2 targets, hurts in 1" in md and "| > 200 |" not in md


def test_bench_transfer_cli_quick_end_to_end_and_resume(tmp_path, capsys, monkeypatch):
    small = replace(transfer.PROFILES["quick"], base_episodes={"area_one": 120}, episodes={"area_one": 100})
    monkeypatch.setitem(transfer.PROFILES, "quick", small)
    out = tmp_path / "tr"
    assert main(["bench", "transfer", "--quick", "--out", str(out), "--workers", "2", "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "8 runs (8 computed, 0 read back)" in text and "Transfer helps in" in text
    for name in ("curves.csv", "table.md", "summary.json", "area_one_budget.png", "area_one_terminal.png", "area_one_start.png"):
        assert (out / name).stat().st_size > 0
    assert len(list((out / "bases").glob("*.pt"))) == 2
    rows = list(csv.DictReader((out / "curves.csv").open()))
    assert {r["init"] for r in rows} == {"base", "random", "fine-tune"} and len(rows) == 2 * 2 + 6 * 2
    summary = json.loads((out / "summary.json").read_text())
    assert [ln["experiment"] for ln in summary["lines"]] == ["budget", "terminal", "start"]
    assert main(["bench", "transfer", "--quick", "--out", str(out), "--workers", "1", "--quiet"]) == 0
    assert "8 runs (0 computed, 8 read back)" in capsys.readouterr().out


def test_bench_policy_cli_quick_with_a_reference(tmp_path, capsys, monkeypatch):
    configs = replace(paper.PROFILES["quick"], rl_episodes={"area_one": 30, "area_two": 30})
    small = replace(policy_bench.PROFILES["quick"], train_episodes={"area_one": 150}, configs=configs)
    monkeypatch.setitem(policy_bench.PROFILES, "quick", small)
    ref = tmp_path / "ref"
    (ref / "cells").mkdir(parents=True)
    # a made-up RL reference: the tours easy to match (1 nat), the non-tours out of reach (1000 nats)
    for c in paper.make_cells(configs, ("area_one",), planners=("rl",)):
        row = {**c, "mi": 1.0 if c["end"] == 0 else 1000.0, "cost": 0.0, "wall_s": 0.0, "path": [0], "complete": True}
        (ref / "cells" / f"{paper.cell_id(c)}.json").write_text(json.dumps(row))
    out = tmp_path / "pol"
    assert main(["bench", "policy", "--quick", "--out", str(out), "--reference", str(ref), "--workers", "1", "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "5 runs (5 computed" in text and (out / "zero_shot.png").stat().st_size > 1000
    assert (out / "area_one_policy_training.png").stat().st_size > 1000
    rows = json.loads((out / "summary.json").read_text())["configs"]
    assert len(rows) == 4
    for r in rows:
        if r["end"] == 0:  # matched zero-shot: no fine-tuning at all
            assert r["matched"] and r["episodes"] == 0 and r["mi"] == r["zero_shot_mi"]
        else:  # not matched within the cap: the fine-tuned run's best, never below the zero-shot walk
            assert not r["matched"] and r["episodes"] is None and r["mi"] >= r["zero_shot_mi"] - 1e-12
    table = (out / "table.md").read_text()
    assert "fine-tuning matched RL in 2 of 4" in table and "> 30 (best" in table
    assert main(["bench", "policy", "--quick", "--out", str(out), "--reference", str(ref), "--quiet"]) == 0
    assert "(0 computed, 5 read back)" in capsys.readouterr().out


@pytest.mark.parametrize("argv, message", [
    (["bench", "transfer", "--quick", "--worlds", "area_two"], "covers worlds area_one"),
    (["bench", "transfer", "--workers", "0"], "--workers must be >= 1"),
    (["bench", "policy", "--quick", "--reference", "nowhere"], "holds no bench paper results"),
])
def test_bench_transfer_and_policy_bad_input(tmp_path, capsys, argv, message):
    assert main(argv + ["--out", str(tmp_path / "x"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_bench_policy_with_a_reference_of_other_rl_options_is_one_line_and_exit_2(tmp_path, capsys, monkeypatch):
    """A --reference whose RL runs are all of other options (earlier RL defaults: another fingerprint)
    would leave nothing to fine-tune towards: one line and exit 2, not a silent zero-shot-only run.
    The same folder as the implicit default (recordings/bench_paper_quick) is said so, then zero-shot."""
    ref = tmp_path / "recordings" / "bench_paper_quick"
    (ref / "cells").mkdir(parents=True)
    for c in paper.make_cells(paper.PROFILES["quick"], ("area_one",), planners=("rl",)):
        row = {**c, "defaults": "0" * 12, "mi": 20.0, "cost": 0.0, "wall_s": 0.0, "path": [0], "complete": True}
        (ref / "cells" / f"{paper.cell_id(c)}.json").write_text(json.dumps(row))
    assert main(["bench", "policy", "--quick", "--out", str(tmp_path / "pol"), "--reference", str(ref), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "holds no RL run of these configurations with the current RL options" in err[0]
    assert not (tmp_path / "pol").exists() or not any((tmp_path / "pol").rglob("*.json"))

    class Started(Exception):
        pass

    refs = []

    def sweep_started(out_dir, profile, worlds, seed, ref, *rest, **kw):
        refs.append(ref)
        raise Started

    monkeypatch.setattr(policy_bench, "run_policy_bench", sweep_started)
    monkeypatch.chdir(tmp_path)
    with pytest.raises(Started):
        main(["bench", "policy", "--quick", "--out", str(tmp_path / "pol"), "--quiet"])
    assert refs == [{}] and "holds no RL run of the current RL options to compare with: zero-shot MI only" in \
        capsys.readouterr().err
