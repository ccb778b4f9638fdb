"""`robot-ipp bench transfer` (Figs. 10-12) and `robot-ipp bench policy` (one policy, 20 configurations)."""

import csv
import json
from dataclasses import replace
from pathlib import Path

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


def test_episodes_to_95_percent_is_the_first_epoch_at_95_not_90_percent_and_first_reward_is_the_first_epochs():
    """A hand-made pair whose crossings are known: best MI 20, so 95 % is 19 and 99 % is 19.8. The
    random run's reward is 18.5 at 100 episodes (over 90 %, under 95 %) and 19 at 150; its best MI
    19.8 at 100; the fine-tuned run's reward starts at 12 and is 19.5 at 100. The first-epoch
    reward is the curve's first, not its last."""
    cfg = {"world": "area_one", "role": "terminal", "start": 0, "end": 7, "budget": 50.0}
    rows = [{**cfg, "init": "random", "mi": 20.0, "curve": _curve([(5.0, 15.0), (18.5, 19.8), (19.0, 20.0)])},
            {**cfg, "init": "fine-tune", "mi": 19.9, "curve": _curve([(12.0, 19.0), (19.5, 19.5), (19.9, 19.9)])}]
    [line] = transfer.pair_summary(rows)
    assert line["best"] == 20.0 and (line["experiment"], line["start"], line["end"], line["budget"]) == ("terminal", 0, 7, 50.0)
    assert line["random"] == {"mi": 20.0, "reward95": 150, "best99": 100, "first_reward": 5.0}
    assert line["fine-tune"] == {"mi": 19.9, "reward95": 100, "best99": 150, "first_reward": 12.0}
    assert transfer.episodes_to(rows[0]["curve"], 19.0, "avg_reward") == 150
    assert transfer.episodes_to(rows[0]["curve"], 21.0, "avg_reward") is None
    # a target of one run only (the other not finished yet) has no line
    assert transfer.pair_summary(rows[:1]) == []


def test_verdict_is_no_difference_when_both_get_there_together_or_neither_does():
    """Equal episodes to 95 % (or both never): no difference; only the fine-tuned one never: hurts;
    only the random one never: helps."""
    def line(fine, rand):
        return {"fine-tune": {"reward95": fine}, "random": {"reward95": rand}}

    assert transfer.verdict(line(100, 100)) == "no difference"
    assert transfer.verdict(line(None, None)) == "no difference"
    assert transfer.verdict(line(None, 3000)) == "hurts" and transfer.verdict(line(3000, None)) == "helps"
    assert transfer.verdict(line(50, 100)) == "helps" and transfer.verdict(line(150, 100)) == "hurts"


def test_transfer_table_rows_written_out():
    """The table's row of each target, written out: random before fine-tuned in every column, "> N"
    with N the target runs' episodes (the profile's ``episodes``, not its base episodes) where a
    run never gets to 95 % / 99 %, and the counts of each verdict."""
    base = {"world": "area_one", "start": 0, "end": 0, "budget": 32.0, "best": 20.0}
    lines = [{**base, "experiment": "budget",
              "random": {"mi": 20.0, "reward95": 150, "best99": 100, "first_reward": 5.0},
              "fine-tune": {"mi": 19.5, "reward95": None, "best99": None, "first_reward": 12.25}},
             {**base, "experiment": "start", "start": 4, "end": 26,
              "random": {"mi": 18.0, "reward95": 50, "best99": 50, "first_reward": 1.0},
              "fine-tune": {"mi": 18.0, "reward95": 50, "best99": 100, "first_reward": 2.0}}]
    md = transfer.markdown(lines, transfer.PROFILES["quick"], {"machine": "m", "wall_s": 90, "invocations": 2})
    rows = [ln for ln in md.splitlines() if ln.startswith("| area_one")]
    assert rows == ["| area_one | budget | 0 → 0 | 32 | 20.0000 | 19.5000 | 150 / > 200 | 100 / > 200 | 5.00 / 12.25 | hurts |",
                    "| area_one | start | 4 → 26 | 32 | 18.0000 | 18.0000 | 50 / 50 | 50 / 100 | 1.00 / 2.00 | no difference |"]
    assert "wall time 1.5 min over 2 invocation(s)" in md
    assert "**Transfer helps in 0 of 2 targets, hurts in 1, makes no difference in 1.**" in md


def test_curves_csv_written_out(tmp_path):
    """curves.csv: one line per epoch of every run, in (world, experiment, start, end, budget, init)
    order, a base run's init "base", every column under its own header."""
    cfg = {"world": "area_one", "start": 0, "end": 0, "budget": 30.0}
    curve = [{"epoch": 1, "episodes": 50, "avg_reward": 1.25, "valid_frac": 0.5, "best_mi": 7.5, "epsilon": 0.875},
             {"epoch": 2, "episodes": 100, "avg_reward": 2.5, "valid_frac": 0.75, "best_mi": 8.0, "epsilon": 0.5}]
    rows = [{**cfg, "role": "budget", "init": "random", "curve": curve[:1]},
            {**cfg, "role": "base-tour", "curve": curve},
            {**cfg, "role": "budget", "init": "fine-tune", "curve": curve[1:]}]
    transfer.write_curves(tmp_path / "c.csv", rows)
    assert (tmp_path / "c.csv").read_text().splitlines() == [
        "world,experiment,start,end,budget,init,epoch,episodes,avg_reward,valid_frac,best_mi,epsilon",
        "area_one,base-tour,0,0,30.0,base,1,50,1.250000,0.5000,7.500000,0.8750",
        "area_one,base-tour,0,0,30.0,base,2,100,2.500000,0.7500,8.000000,0.5000",
        "area_one,budget,0,0,30.0,fine-tune,2,100,2.500000,0.7500,8.000000,0.5000",
        "area_one,budget,0,0,30.0,random,1,50,1.250000,0.5000,7.500000,0.8750"]


def test_spread_vertices_on_a_line_of_known_distances():
    """Vertices 0..10 at distance v from vertex 0 (the anchor, excluded): one vertex is the median
    one (5.5: 5 and 6 tie, the lower id wins); three are those nearest the 10th, 50th and 90th
    percentiles (1.9, 5.5, 9.1: 2, 5, 9); a vertex nearest two percentiles is picked once, the
    next nearest standing in."""
    from types import SimpleNamespace

    import numpy as np

    d = np.abs(np.subtract.outer(np.arange(11.0), np.arange(11.0)))
    world = SimpleNamespace(shortest=d, n_vertices=11)
    assert transfer.spread_vertices(world, 0, {0}, 1, lambda v: True) == [5]
    assert transfer.spread_vertices(world, 0, {0}, 3, lambda v: True) == [2, 5, 9]
    assert transfer.spread_vertices(world, 0, {0}, 3, lambda v: v in (3, 9)) == [3, 9]  # 0.5 -> 6 ties 3 and 9
    assert transfer.spread_vertices(world, 0, {0}, 2, lambda v: v <= 2) == [1, 2]


def test_other_terminals_spread_from_the_base_terminal_and_starts_from_the_base_start(area_one, tmp_path):
    """The terminal targets' v_t are spread by distance from the base's v_t (26), among those within
    B of v_s; the start targets' v_s by distance from the base's v_s (0), among those within B of
    v_t: the paper's "distance from the base"."""
    sp = area_one.shortest
    _, targets = transfer.make_cells(transfer.PROFILES["full"], ("area_one",), 0, tmp_path)
    ends = list(dict.fromkeys(t["end"] for t in targets if t["role"] == "terminal"))
    starts = list(dict.fromkeys(t["start"] for t in targets if t["role"] == "start"))
    assert ends == transfer.spread_vertices(area_one, 26, {0, 26}, 3, lambda v: sp[0, v] <= 50)
    assert starts == transfer.spread_vertices(area_one, 0, {0, 26}, 3, lambda v: sp[v, 26] <= 50)
    assert all(t["start"] == 0 for t in targets if t["role"] == "terminal")
    assert all(t["end"] == 26 for t in targets if t["role"] == "start")
    assert ends != transfer.spread_vertices(area_one, 0, {0, 26}, 3, lambda v: sp[0, v] <= 50)  # the anchor matters


def fake_transfer_run(cell: dict) -> dict:
    """A stand-in transfer run: a base writes its checkpoint; MI from the cell; a two-epoch curve."""
    if "_checkpoint" in cell:
        Path(cell["_checkpoint"]).parent.mkdir(parents=True, exist_ok=True)
        Path(cell["_checkpoint"]).write_bytes(b"net")
    mi = cell["budget"] / 10 + (0.5 if cell.get("init") == "fine-tune" else 0.0)
    curve = [{"epoch": k, "episodes": 10 * k, "avg_reward": mi * k / 2, "valid_frac": 1.0, "best_mi": mi, "epsilon": 0.1}
             for k in (1, 2)]
    return {**cell, "mi": mi, "cost": cell["budget"], "wall_s": 0.0, "path": [cell["start"], cell["end"]],
            "complete": True, "effort": 20, "curve": curve}


@pytest.fixture
def serial_transfer(monkeypatch):
    """run_transfer in this process: the fake run, cells run one after the other, no figures; returns
    the ids of the cells run."""
    import robot_ipp.plots

    ran = []

    def run_cells(fn, cells, *args, **kw):
        for c in cells:
            ran.append(transfer.transfer_id(c))
            yield c, fn(c)

    monkeypatch.setattr(transfer, "run_transfer_cell", fake_transfer_run)
    monkeypatch.setattr(paper, "run_cells", run_cells)
    monkeypatch.setattr(robot_ipp.plots, "plot_transfer", lambda pairs, title, path: path)
    return ran


def test_a_base_whose_checkpoint_went_missing_is_trained_again(tmp_path, serial_transfer):
    """A rerun into a finished folder runs nothing; with one base's checkpoint deleted, that base
    alone runs again (its fine-tuned targets need the file), and the targets are read back."""
    prof = transfer.PROFILES["quick"]
    out = tmp_path / "tr"
    transfer.run_transfer(out, prof)
    assert len(serial_transfer) == 8
    serial_transfer.clear()
    transfer.run_transfer(out, prof)
    assert serial_transfer == []
    bases, _ = transfer.make_cells(prof, ("area_one",), 0, out)
    Path(bases[1]["_checkpoint"]).unlink()
    transfer.run_transfer(out, prof)
    assert serial_transfer == [transfer.transfer_id(bases[1])] and Path(bases[1]["_checkpoint"]).is_file()


def test_reports_cover_the_runs_of_other_worlds_in_the_folder(tmp_path, serial_transfer):
    """A sweep run in parts (--worlds area_one, then --worlds area_two): the second part's table,
    summary and curves.csv cover both worlds' targets; the first part's runs are read back, not run."""
    prof = replace(transfer.PROFILES["quick"], worlds=("area_one", "area_two"),
                   tour_base={"area_one": (0, 0, 30.0), "area_two": (0, 0, 100.0)},
                   path_base={"area_one": (0, 26, 30.0), "area_two": (0, 60, 100.0)},
                   budgets={"area_one": (32.0,), "area_two": (105.0,)},
                   base_episodes={"area_one": 20, "area_two": 20}, episodes={"area_one": 20, "area_two": 20})
    out = tmp_path / "tr"
    transfer.run_transfer(out, prof, worlds=("area_one",))
    first = len(serial_transfer)
    rows, _, _ = transfer.run_transfer(out, prof, worlds=("area_two",))
    assert {r["world"] for r in rows} == {"area_two"} and len(serial_transfer) == 2 * first
    lines = json.loads((out / "summary.json").read_text())["lines"]
    assert [(ln["world"], ln["experiment"]) for ln in lines] == [
        (w, e) for w in ("area_one", "area_two") for e in ("budget", "terminal", "start")]
    assert sum(ln.startswith("| area_one") for ln in (out / "table.md").read_text().splitlines()) == 3
    assert {r["world"] for r in csv.DictReader((out / "curves.csv").open())} == {"area_one", "area_two"}


def test_policy_table_rows_and_summary_written_out():
    """bench policy's table of made-up rows, written out: zero-shot / RL as a percentage, "—" where
    there is no reference, "> cap (best ...)" where fine-tuning did not get there; the summary's
    mean, min and max of the fractions and the median (not the mean) of the episodes matched in."""
    train = {"world": "area_one", "options": {"episodes": 600, "budgets": [25.0, 40.0]}, "wall_s": 120.0,
             "evals": [{"mean_mi": 1.0}, {"mean_mi": 2.5}]}

    def row(world, end, budget, target, zs, matched=True, episodes=None, mi=None):
        return {"world": world, "start": 0, "end": end, "budget": budget, "target": target, "zero_shot_mi": zs,
                "matched": matched, "episodes": episodes, "mi": zs if mi is None else mi, "options": {"cap": 500}}

    rows = [row("area_two", 0, 100.0, 50.0, 40.0, matched=False, mi=45.5),
            row("area_one", 26, 35.0, None, 5.0, matched=False, episodes=0),
            row("area_one", 26, 30.0, 10.0, 9.0, episodes=200),
            row("area_one", 0, 35.0, 16.0, 4.0, episodes=900),
            row("area_one", 0, 30.0, 20.0, 15.0, episodes=100)]
    md = policy_bench.markdown(rows, [train], policy_bench.PROFILES["quick"], {"machine": "m", "wall_s": 30, "invocations": 1})
    lines = md.splitlines()
    assert "- area_one: one conditioned network trained for 600 episodes on <any v_s, any v_t (half tours), B ~ U[25, 40] m> " \
           "in 2.0 min; zero-shot mean MI on its 20 validation configurations 1.000 (untrained) -> 2.500." in lines
    assert [ln for ln in lines if ln.startswith("| area_")] == [
        "| area_one | 0 → 0 | 30 | 20.0000 | 15.0000 | 75.0 % | 100 |",
        "| area_one | 0 → 0 | 35 | 16.0000 | 4.0000 | 25.0 % | 900 |",
        "| area_one | 0 → 26 | 30 | 10.0000 | 9.0000 | 90.0 % | 200 |",
        "| area_one | 0 → 26 | 35 | — | 5.0000 | — | — |",
        "| area_two | 0 → 0 | 100 | 50.0000 | 40.0000 | 80.0 % | > 500 (best 45.5000) |"]
    assert lines[-1] == ("**Zero-shot: 67.5 % of the per-configuration RL result on average (min 25.0 %, max 90.0 %) "
                         "over 4 configurations; fine-tuning matched RL in 3 of 4, median 200 episodes.**")


def test_a_policy_cell_fine_tunes_only_below_its_target_and_counts_the_episodes_to_it(tmp_path, monkeypatch):
    """run_policy_cell with stand-in planners: the zero-shot walk has MI 10; fine-tuning's best walk
    is 10.5, 11.5, 12, 12.5 after 50, 100, 150, 200 episodes. A target the zero-shot walk meets
    (exactly 10) is matched in 0 episodes without fine-tuning; none is zero-shot only, not matched;
    12 is matched at 150 episodes, where fine-tuning stops (a report after the stop does not move
    that count); 100 is never matched (episodes None)."""
    from types import SimpleNamespace

    import robot_ipp.planners

    ran = []

    def run_planner(name, problem, rng, options=None, progress=None):
        if name == "policy":
            return SimpleNamespace(mi=10.0, path=[0, 1, 0], wall_s=0.5)
        for done, best in ((50, 10.5), (100, 11.5), (150, 12.0), (200, 12.5)):
            ran.append(done)
            progress(done, options.episodes, {"best_mi": best})
            if options.stop():
                break
        progress(done + 10, options.episodes, {"best_mi": best})  # a closing report after the stop
        return SimpleNamespace(mi=best, path=[0, 2, 0], wall_s=1.0)

    monkeypatch.setattr(robot_ipp.planners, "run_planner", run_planner)
    _, configs = policy_bench.make_cells(policy_bench.PROFILES["quick"], ("area_one",), 0, tmp_path)

    def run(target):
        ran.clear()
        return policy_bench.run_policy_cell({**configs[0], "target": target})

    r = run(10.0)
    assert (r["matched"], r["episodes"], r["mi"], r["path"], ran) == (True, 0, 10.0, [0, 1, 0], [])
    r = run(None)
    assert (r["matched"], r["episodes"], r["mi"], ran) == (False, 0, 10.0, [])
    r = run(12.0)
    assert (r["matched"], r["episodes"], r["mi"], r["path"], r["zero_shot_mi"], ran) == (True, 150, 12.0, [0, 2, 0], 10.0,
                                                                                       [50, 100, 150])
    r = run(100.0)
    assert (r["matched"], r["episodes"], r["mi"], ran) == (False, None, 12.5, [50, 100, 150, 200])
