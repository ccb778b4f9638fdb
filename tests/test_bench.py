"""`robot-ipp bench paper`: cells, resume, backends, reports."""

import csv
import json

import numpy as np
import pytest

from robot_ipp.bench.paper import (
    PROFILES,
    best_at,
    best_planners,
    cell_id,
    make_cells,
    markdown_table,
    run_paper,
    summarise,
    sweep,
)
from robot_ipp.cli import main
from robot_ipp.errors import UserError


def fake_run(cell: dict) -> dict:
    """A stand-in planner run (top level, so worker processes can unpickle it): MI from the cell."""
    mi = cell["budget"] / 10 + {"rl": 1.0, "ga": 0.5, "greedy": 0.0, "rg": 0.2, "brute": 1.0}[cell["planner"]]
    mi += 0.01 * cell["seed"] if cell["planner"] == "ga" else 0.0
    return {**cell, "mi": mi, "cost": cell["budget"], "wall_s": 0.01, "path": [cell["start"], cell["end"]],
            "complete": cell["planner"] != "brute" or cell["budget"] < 40, "effort": 1}


def test_full_profile_is_the_papers_20_configurations():
    cells = make_cells(PROFILES["full"])
    configs = {(c["world"], c["start"], c["end"], c["budget"]) for c in cells}
    assert len(configs) == 20
    assert {c[2] for c in configs if c[0] == "area_one"} == {0, 26} and {c[2] for c in configs if c[0] == "area_two"} == {0, 60}
    by = {p: [c for c in cells if c["planner"] == p] for p in ("rl", "ga", "greedy", "rg", "brute")}
    assert len(by["rl"]) == len(by["ga"]) == 100 and len(by["greedy"]) == len(by["rg"]) == 20
    assert sorted((c["end"], c["budget"]) for c in by["brute"]) == [(e, b) for e in (0, 26) for b in (30.0, 35.0, 40.0)]
    # equal effort: RL episodes == GA population x generations
    for c in by["rl"]:
        assert c["options"]["episodes"] == {"area_one": 5000, "area_two": 10000}[c["world"]]
    for c in by["ga"]:
        assert 100 * c["options"]["generations"] == {"area_one": 5000, "area_two": 10000}[c["world"]]
    assert len({cell_id(c) for c in cells}) == len(cells)


def test_sweep_resumes_from_finished_cells(tmp_path):
    cells = make_cells(PROFILES["quick"], ("area_one",))
    seen = []
    rows = sweep(tmp_path, cells, workers=2, on_done=lambda r, computed: seen.append(computed), run=fake_run)
    assert len(rows) == len(cells) and all(seen)
    # a damaged cell file (a crash mid-write elsewhere) is recomputed; the others are read back
    victim = tmp_path / "cells" / f"{cell_id(cells[0])}.json"
    victim.write_text('{"world": "area_on')
    seen.clear()
    rows2 = sweep(tmp_path, cells, workers=1, on_done=lambda r, computed: seen.append(computed), run=fake_run)
    assert sorted(seen) == [False] * (len(cells) - 1) + [True]
    key = lambda r: cell_id(r)  # noqa: E731
    assert sorted(rows2, key=key) == sorted(rows, key=key)
    assert json.loads(victim.read_text())["mi"] == fake_run(cells[0])["mi"]


def test_best_at_lists_the_epochs_where_the_best_rose():
    curve = [{"episodes": 50, "best_mi": float("-inf")}, {"episodes": 100, "best_mi": 3.0},
             {"episodes": 150, "best_mi": 3.0}, {"episodes": 200, "best_mi": 4.5}]
    assert best_at(curve) == [[100, 3.0], [200, 4.5]]


def test_an_rl_cell_records_when_its_answer_was_found():
    from robot_ipp.bench.paper import run_cell

    cell = {"world": "area_one", "start": 0, "end": 26, "budget": 30.0, "planner": "rl", "seed": 0,
            "options": {"episodes": 150}}
    row = run_cell(cell)
    eps, mis = zip(*row["best_at"])
    assert list(eps) == sorted(set(eps)) and list(mis) == sorted(set(mis)) and eps[-1] <= 90  # 150 - the climb's 60
    assert mis[-1] == pytest.approx(row["polish"]["mi_before"], rel=1e-12) and row["polish"]["trials"] == 60
    assert row["mi"] == row["polish"]["starts"][row["polish"]["won"]][1] >= mis[-1]  # the answer: the best climb's
    assert "numpy " in row["versions"] and row["cpu"] and row["torch_cpu"] in ("DEFAULT", "AVX2", "AVX512", "ZVECTOR", "VSX", "SVE256")
    assert "best_at" not in run_cell({**cell, "planner": "greedy", "options": {}})


def test_rows_of_other_planner_defaults_are_recomputed(tmp_path, monkeypatch):
    """A saved row is read back only while the planner's options (defaults included) are the same."""
    from robot_ipp.planners import options_fingerprint, rl

    cells = [c for c in make_cells(PROFILES["quick"], ("area_one",)) if c["planner"] in ("rl", "ga")][:4]
    assert all(c["defaults"] == options_fingerprint(c["planner"], **c["options"]) for c in cells)
    sweep(tmp_path, cells, workers=1, run=fake_run)
    # an RL default changes (as when the RL issue adopts an improvement): only the RL rows are stale
    monkeypatch.setattr(rl.RLOptions, "__init__", _with_default(rl.RLOptions.__init__, n_step=5))
    cells2 = [c for c in make_cells(PROFILES["quick"], ("area_one",)) if c["planner"] in ("rl", "ga")][:4]
    changed = {cell_id(a) for a, b in zip(cells, cells2) if a["defaults"] != b["defaults"]}
    assert changed == {cell_id(c) for c in cells if c["planner"] == "rl"} and changed
    before = {cell_id(c): (tmp_path / "cells" / f"{cell_id(c)}.json").read_text() for c in cells}
    seen = []
    sweep(tmp_path, cells2, workers=1, on_done=lambda r, computed: seen.append((cell_id(r), computed)), run=fake_run)
    assert {i for i, computed in seen if computed} == changed
    # each recomputed row's earlier one is set aside whole, named by its fingerprint, and not read back
    aside = {f.name: f.read_text() for f in (tmp_path / "cells" / "superseded").iterdir()}
    assert aside == {f"{cell_id(c)}.{c['defaults']}.json": before[cell_id(c)] for c in cells if cell_id(c) in changed}
    assert all(json.loads((tmp_path / "cells" / f"{cell_id(c)}.json").read_text())["defaults"] == c["defaults"]
               for c in cells2)


def test_an_option_at_its_neutral_value_leaves_the_fingerprint_as_it_was(monkeypatch):
    """An option added later (``RLOptions.NEUTRAL``) at the value that plans as before is not part of
    the fingerprint, so rows recorded before it existed stay current; any other value is."""
    from robot_ipp.planners import options_fingerprint, rl

    assert rl.RLOptions.NEUTRAL == {"eps_spread": 1.0, "q_noise": 0.0, "q_noise_decay": False, "go_explore": 0,
                                   "archive_cells": 10, "go_explore_end": 1.0, "go_explore_learn_return": True,
                                   "go_explore_start": 0.0, "go_explore_from": "archive", "go_explore_min_steps": 0.0,
                                   "polish": 0, "polish_share": 0.0, "polish_from": "best", "polish_shift": 0.0,
                                   "polish_fresh": False, "polish_distinct": False, "polish_anneal": 0.0,
                                   "imitate_elites": 1, "elite_distance": 0.25, "elite_until": 1.0,
                                   "coverage_input": False}
    base = options_fingerprint("rl", episodes=5000, eps_spread=1.0)
    assert options_fingerprint("rl", episodes=5000, eps_spread=4.0) != base
    monkeypatch.setattr(rl.RLOptions, "NEUTRAL", {})  # were it counted, the digest would move
    assert options_fingerprint("rl", episodes=5000, eps_spread=1.0) != base


def _with_default(init, **defaults):
    def wrapped(self, *args, **kw):
        init(self, *args, **{**defaults, **kw})
    return wrapped


def test_ray_backend_on_a_local_cluster(tmp_path):
    pytest.importorskip("ray")
    cells = make_cells(PROFILES["quick"], ("area_one",))[:6]
    rows = sweep(tmp_path, cells, workers=2, backend="ray", run=fake_run)
    assert sorted(r["mi"] for r in rows) == sorted(fake_run(c)["mi"] for c in cells)
    assert len(list((tmp_path / "cells").glob("*.json"))) == 6


def test_sigterm_during_run_cells_raises_keyboard_interrupt_and_restores_the_handler():
    """While a process-pool sweep runs, SIGTERM becomes KeyboardInterrupt in the caller (so its
    cleanup stops the workers); after the sweep, the handler that was there before is back."""
    import os
    import signal

    from robot_ipp.bench.runner import run_cells

    seen = []
    before = signal.signal(signal.SIGTERM, lambda signum, frame: seen.append(signum))  # not pytest's death
    try:
        mine = signal.getsignal(signal.SIGTERM)
        cells = make_cells(PROFILES["quick"], ("area_one",))[:6]
        got = []
        with pytest.raises(KeyboardInterrupt):
            for _cell, row in run_cells(fake_run, cells, workers=1):
                got.append(row)
                os.kill(os.getpid(), signal.SIGTERM)
                for _ in range(100):  # the handler runs at the next bytecode boundary
                    pass
        assert len(got) == 1 and not seen  # stopped at the first cell, by our handler, not the sentinel
        assert signal.getsignal(signal.SIGTERM) is mine
        # the next sweep runs whole, and leaves the handler as it found it too
        assert sorted(r["mi"] for _, r in run_cells(fake_run, cells, workers=1)) == sorted(fake_run(c)["mi"] for c in cells)
        assert signal.getsignal(signal.SIGTERM) is mine
    finally:
        signal.signal(signal.SIGTERM, before)


def test_table_bolds_winners_counts_rl_and_states_losses():
    cells = make_cells(PROFILES["quick"], ("area_one",))
    rows = [fake_run(c) for c in cells]
    rows = [r if not (r["planner"] == "rl" and r["budget"] == 35 and r["end"] == 26) else {**r, "mi": 0.1} for r in rows]
    text = markdown_table(summarise(rows), "t")
    assert "**RL is best (or tied) in 3 of 4 configurations.**" in text
    assert "| area_one | 0 → 0 | 30 | **4.0000 ± 0.0000** |" in text  # RL ties brute: both bold
    assert "**4.0000**" in text  # brute
    assert "- area_one 0 → 26, B = 35 m: RL 0.1000 vs brute 4.5000 (-97.78 %)" in text
    assert "RL equals the brute-force optimum in 6 of 8 runs" in text
    assert ("Mean ± sample std over seeds (RL: area_one 2; GA: area_one 2 seeds); greedy, RG and brute force run "
            "once; bold: the best mean; † brute force stopped at its time cap") in text


def test_ties_and_the_optimum_are_equal_to_rounding_only():
    """"Best (or tied)" and "equals the brute-force optimum" allow float rounding (1e-9 relative),
    not a shortfall: a mean 0.01 % below the best is neither bold nor tied, and an RL run 1e-6
    below the optimum does not count as reaching it, though both print as the same 4 decimals."""
    cells = [c for c in make_cells(PROFILES["quick"], ("area_one",)) if c["budget"] == 30 and c["end"] == 0]
    opt = 20.0
    mi = {"brute": opt, "ga": opt * (1 - 1e-4), "rg": opt * (1 - 1e-12), "greedy": 1.0}
    rows = [{**c, "mi": mi.get(c["planner"], opt * (1 - 1e-6) if c["seed"] else opt), "complete": True, "wall_s": 1.0}
            for c in cells]
    summary = summarise(rows)
    assert best_planners(next(iter(summary.values()))) == {"brute", "rg"}
    text = markdown_table(summary, "t")
    assert "RL is best (or tied) in 0 of 1 configurations." in text
    assert "RL equals the brute-force optimum in 1 of 2 runs" in text


def test_table_of_a_sweep_without_rl_or_ga_states_no_seeds_and_no_rl_count():
    """--planners greedy brute: no empty "( seeds)" and no "RL is best in 0 of 0"; the legend names
    only the planners in the table."""
    rows = [fake_run(c) for c in make_cells(PROFILES["quick"], ("area_one",), planners=("greedy", "brute"))]
    text = markdown_table(summarise(rows), "t")
    assert "| world | v_s → v_t | B [m] | greedy | brute |" in text
    assert "seeds" not in text and "RL is best" not in text
    assert "\ngreedy and brute force run once; bold: the best mean; † brute force stopped" in text
    rows = [fake_run(c) for c in make_cells(PROFILES["quick"], ("area_one",), planners=("rl", "ga"))]
    text = markdown_table(summarise(rows), "t")  # nothing run once, no brute force to mark
    assert "\nMean ± sample std over seeds (RL: area_one 2; GA: area_one 2 seeds); bold: the best mean.\n" in text


def test_run_paper_writes_csv_table_figures_and_keeps_wall_time(tmp_path):
    cells = make_cells(PROFILES["quick"], ("area_one",))
    rows, paths, meta = run_paper(tmp_path, PROFILES["quick"], cells, 2, run=fake_run)
    names = {p.name for p in paths}
    assert names == {"runs.csv", "table.md", "mi_vs_budget.png", "runtime.png"}
    assert all(p.stat().st_size > 0 for p in paths)
    with (tmp_path / "runs.csv").open() as fh:
        table = list(csv.DictReader(fh))
    assert len(table) == len(rows) == 28 and set(table[0]) >= {"planner", "seed", "mi", "cost", "wall_s", "path"}
    _, _, meta2 = run_paper(tmp_path, PROFILES["quick"], cells, 2, run=fake_run)
    assert meta2["invocations"] == 2 and meta2["wall_s"] >= meta["wall_s"]


def test_loss_lines_carry_a_t_test_checked_by_hand():
    """Welch's t-test (seeded winner) and the one-sample t-test (winner run once), against the
    formulas; nothing when the runs cannot be tested."""
    from scipy.stats import t as student

    from robot_ipp.bench.paper import loss_test

    a, b = np.array([27.98, 27.90, 28.00]), np.array([28.33, 28.36, 28.44, 28.17, 28.38])
    va, vb = a.var(ddof=1) / len(a), b.var(ddof=1) / len(b)
    tw = (a.mean() - b.mean()) / np.sqrt(va + vb)
    df = (va + vb) ** 2 / (va**2 / (len(a) - 1) + vb**2 / (len(b) - 1))
    assert loss_test(list(a), list(b)) == f"Welch t-test p = {2 * student.sf(abs(tw), df):.2g}"
    t1 = (a.mean() - 28.2) / (a.std(ddof=1) / np.sqrt(len(a)))
    assert loss_test(list(a), [28.2]) == f"one-sample t-test p = {2 * student.sf(abs(t1), len(a) - 1):.2g}"
    assert loss_test([1.0], [2.0, 3.0]) == loss_test([1.0, 1.0], [2.0]) == loss_test([1.0, 1.0], [2.0, 2.0]) == ""
    assert loss_test([1.0, 1.0], [2.0, 2.5]).startswith("Welch t-test p = ")


def test_summary_std_is_the_sample_standard_deviation():
    """± is the sample std (n - 1), the usual estimate from a few seeds; one run has none. The run
    time (Fig. 13's) is the mean over the seeds."""
    cell = make_cells(PROFILES["quick"], ("area_one",))[0]
    rows = [{**cell, "seed": k, "mi": v, "complete": True, "wall_s": w} for k, (v, w) in enumerate(((1.0, 1.0), (2.0, 2.0),
                                                                                                     (4.0, 6.0)))]
    got = summarise(rows)[(cell["world"], cell["start"], cell["end"], cell["budget"])][cell["planner"]]
    assert got["mean"] == pytest.approx(7 / 3) and got["std"] == pytest.approx(np.sqrt(7 / 3))  # sum sq dev 14/3, / 2
    assert got["wall_s"] == pytest.approx(3.0)
    assert summarise(rows[:1])[(cell["world"], cell["start"], cell["end"], cell["budget"])][cell["planner"]]["std"] == 0.0


def test_reports_cover_every_saved_seed_and_the_csv_names_effort_and_options(tmp_path):
    """A sweep run with --seeds 3 earlier stays in the table when a later invocation asks for fewer."""
    rl_cells = lambda seeds: [c for c in make_cells(PROFILES["quick"], ("area_one",), seeds) if c["planner"] == "rl"]  # noqa: E731
    run_paper(tmp_path, PROFILES["quick"], rl_cells(3), 1, run=fake_run)
    rows, _, _ = run_paper(tmp_path, PROFILES["quick"], rl_cells(1), 1, run=fake_run)
    assert len(rows) == 4  # this invocation: seed 0 of 4 configurations, read back
    with (tmp_path / "runs.csv").open() as fh:
        table = list(csv.DictReader(fh))
    assert sorted({int(r["seed"]) for r in table}) == [0, 1, 2] and len(table) == 12
    assert all(r["effort_unit"] == "episodes + local-search trials (polish)" and json.loads(r["options"]) == {"episodes": 500} and r["defaults"]
               for r in table)
    assert "RL: area_one 3 seeds" in (tmp_path / "table.md").read_text()


def test_bench_cli_quick_end_to_end_and_resume(tmp_path, capsys):
    """The real --quick profile on area_one (73-131 s on 2 cores in CI, beside the other pytest worker), then a rerun that computes nothing."""
    out = tmp_path / "b"
    assert main(["bench", "paper", "--quick", "--worlds", "area_one", "--out", str(out), "--quiet", "--workers", "2"]) == 0
    text = capsys.readouterr().out
    assert "28 runs (28 computed, 0 read back)" in text and "RL is best" in text
    with (out / "runs.csv").open() as fh:
        table = list(csv.DictReader(fh))
    brute = {(r["end"], r["budget"]): float(r["mi"]) for r in table if r["planner"] == "brute"}
    complete = {(r["end"], r["budget"]) for r in table if r["planner"] == "brute" and r["complete"] == "True"}
    assert {("0", "30.0"), ("26", "30.0")} <= complete  # 5 s each, far inside the 60 s cap
    assert brute[("0", "30.0")] == pytest.approx(21.7369, abs=1e-4)  # the optimum of the benchmark notes
    assert all(r["cpu"] and r["versions"] for r in table) and {bool(r["torch_cpu"]) for r in table if r["planner"] == "rl"} == {True}
    for r in table:  # nobody beats a complete brute force (a capped one, at 35 m on a busy machine, may be)
        if (r["end"], r["budget"]) in complete:
            assert float(r["mi"]) <= brute[(r["end"], r["budget"])] + 1e-9
    assert main(["bench", "paper", "--quick", "--worlds", "area_one", "--out", str(out), "--quiet"]) == 0
    assert "28 runs (0 computed, 28 read back)" in capsys.readouterr().out


@pytest.mark.parametrize("argv,message", [
    (["--worlds", "area_three"], "covers worlds"),
    (["--workers", "0"], "--workers must be >= 1"),
    (["--seeds", "0"], "--seeds must be from 1 to 100, got 0"),
    (["--planners", "rl", "astar"], "not 'astar'"),
])
def test_bench_cli_bad_input(tmp_path, capsys, argv, message):
    assert main(["bench", "paper", "--quick", "--out", str(tmp_path / "x"), "--quiet", *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("command", ["paper", "transfer", "policy"])
def test_bench_bad_workers_fail_before_the_progress_bar(tmp_path, capsys, command):
    """With the bar on (no --quiet), a bad --workers is still one line and exit 2: it is checked
    before the bar is drawn and before the results folder is made."""
    out = tmp_path / "x"
    assert main(["bench", command, "--quick", "--out", str(out), "--workers", "0"]) == 2
    err = capsys.readouterr().err
    assert err.strip().splitlines() == ["robot-ipp: error: --workers must be >= 1, got 0"]
    assert not out.exists()


@pytest.mark.parametrize("stop", ["ctrl_c", "sigterm"])
def test_bench_ctrl_c_or_sigterm_keeps_finished_cells_and_exits_130(tmp_path, stop):
    """Ctrl-C (SIGINT to the job's process group, workers included) or SIGTERM to the parent
    alone (a scheduler's stop) during a 2-worker sweep: the workers are stopped, finished cells
    stay valid, exit 130 with a one-line hint."""
    import signal
    import subprocess
    import sys
    import time

    from tests.conftest import ctrl_c, job_alive, start_foreground_job

    out = tmp_path / "b"
    proc = start_foreground_job([sys.executable, "-m", "robot_ipp.cli", "bench", "paper", "--quick", "--worlds", "area_one",
                                 "--out", str(out), "--workers", "2", "--quiet"], stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None and len(list((out / "cells").glob("*.json"))) < 1:
        time.sleep(0.2)
    if stop == "ctrl_c":
        ctrl_c(proc)
    else:
        proc.send_signal(signal.SIGTERM)
    t0 = time.time()
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert time.time() - t0 < 15  # it does not wait for the running cell to finish
    lines = err.strip().splitlines()  # the hint alone: no worker's traceback
    assert len(lines) == 1 and lines[0].startswith("robot-ipp: interrupted;"), err
    assert lines[0].endswith("rerun the same command to continue")
    files = list((out / "cells").glob("*.json"))
    assert files and all("mi" in json.loads(f.read_text()) for f in files)
    assert not job_alive(proc, wait_s=5)  # no worker is left running its cell


def test_a_ray_address_nothing_answers_at_is_one_line_at_once():
    """Ray would retry for minutes, filling stderr; a closed port is refused in one line."""
    import socket

    from robot_ipp.bench.runner import check_ray_address

    with socket.socket() as s:  # a port that was free a moment ago and has no listener now
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(UserError, match=f"--ray-address 127.0.0.1:{port}: no Ray cluster answers there"):
        check_ray_address(f"127.0.0.1:{port}")
    with pytest.raises(UserError, match="no Ray cluster answers there"):
        check_ray_address(f"ray://127.0.0.1:{port}")
    check_ray_address("auto")  # left to Ray
    with socket.socket() as s:  # something listening: passes
        s.bind(("127.0.0.1", 0))
        s.listen()
        check_ray_address(f"127.0.0.1:{s.getsockname()[1]}")


def test_read_cell_reads_back_only_a_finished_row_of_the_same_cell(tmp_path):
    """read_cell: a finished row of the cell (the same identity keys) is read back even when its
    file locations ('_' keys, as of a results folder that was moved) differ; a row without an MI
    (unfinished), another cell's row, a damaged file or a missing one are not."""
    from robot_ipp.bench.paper import read_cell

    cell = {"world": "area_one", "start": 0, "end": 26, "budget": 30.0, "planner": "rl", "seed": 1,
            "options": {"episodes": 50}, "defaults": "abc", "_checkpoint": str(tmp_path / "new" / "b.pt")}
    f = tmp_path / "c.json"
    row = {**cell, "_checkpoint": "/old/place/b.pt", "mi": 12.5, "path": [0, 26]}
    f.write_text(json.dumps(row))
    assert read_cell(f, cell) == row
    f.write_text(json.dumps({k: v for k, v in row.items() if k != "mi"}))
    assert read_cell(f, cell) is None
    f.write_text(json.dumps({**row, "seed": 2}))
    assert read_cell(f, cell) is None
    f.write_text(json.dumps({**row, "defaults": "older"}))
    assert read_cell(f, cell) is None
    f.write_text(json.dumps([row]))
    assert read_cell(f, cell) is None
    f.write_text('{"mi": 1')
    assert read_cell(f, cell) is None and read_cell(tmp_path / "none.json", cell) is None


def test_set_aside_moves_only_a_finished_row(tmp_path):
    """set_aside: a finished row moves whole to superseded/<name>.<its fingerprint>.json ("unknown"
    for a row of no fingerprint); a file that holds no finished row (no MI, not JSON) stays where
    it is, to be overwritten; a missing file is nothing to do."""
    from robot_ipp.bench.paper import set_aside

    f = tmp_path / "c.json"
    f.write_text(json.dumps({"mi": 1.0, "defaults": "f00"}))
    before = f.read_text()
    set_aside(f)
    assert not f.exists() and (tmp_path / "superseded" / "c.f00.json").read_text() == before
    f.write_text(json.dumps({"mi": 2.0}))
    set_aside(f)
    assert json.loads((tmp_path / "superseded" / "c.unknown.json").read_text()) == {"mi": 2.0}
    for text in (json.dumps({"world": "area_one", "defaults": "f00"}), "{broken"):
        f.write_text(text)
        set_aside(f)
        assert f.read_text() == text
    assert sorted(p.name for p in (tmp_path / "superseded").iterdir()) == ["c.f00.json", "c.unknown.json"]
    set_aside(tmp_path / "missing.json")


def test_a_sweep_with_nothing_left_to_run_starts_no_workers_and_a_bad_backend_is_one_line(tmp_path):
    """run_cells of no cells yields nothing (no pool of 0 processes), so a sweep read back whole
    runs nothing; an unknown backend is a UserError, not a silent process pool."""
    from robot_ipp.bench.runner import run_cells

    assert list(run_cells(fake_run, [], workers=4)) == []
    cells = make_cells(PROFILES["quick"], ("area_one",))[:3]
    for c in cells:
        (tmp_path / "cells").mkdir(exist_ok=True)
        (tmp_path / "cells" / f"{cell_id(c)}.json").write_text(json.dumps(fake_run(c)))
    seen = []
    rows = sweep(tmp_path, cells, workers=2, on_done=lambda r, computed: seen.append(computed), run=fake_run)
    assert len(rows) == 3 and seen == [False] * 3
    with pytest.raises(UserError, match="unknown backend 'dask'; use one of process, ray"):
        list(run_cells(fake_run, cells, workers=1, backend="dask"))


def worker_view(cell: dict) -> dict:
    """What a worker process sees (top level, for the spawned workers): its pid, thread settings
    and SIGINT handling."""
    import os
    import signal
    import time

    time.sleep(0.2)  # long enough that a second worker, were there one, would take the next cell
    return {**cell, "pid": os.getpid(), "threads": [os.environ.get(v) for v in ("OMP_NUM_THREADS", "MKL_NUM_THREADS",
                                                                               "OPENBLAS_NUM_THREADS")],
            "sigint_ignored": signal.getsignal(signal.SIGINT) == signal.SIG_IGN}


def test_process_workers_run_one_thread_each_leave_ctrl_c_to_the_parent_and_are_as_many_as_asked():
    """Each process worker has one BLAS/OpenMP thread and ignores SIGINT (the parent stops it and
    keeps the finished cells); workers=1 runs every cell in one process, not one per cell."""
    import os

    from robot_ipp.bench.runner import run_cells

    cells = [{"i": i} for i in range(3)]
    got = [row for _, row in run_cells(worker_view, cells, workers=1)]
    assert sorted(r["i"] for r in got) == [0, 1, 2]
    assert all(r["threads"] == ["1", "1", "1"] and r["sigint_ignored"] for r in got)
    assert len({r["pid"] for r in got}) == 1 and got[0]["pid"] != os.getpid()


def _row(end: int, budget: float, planner: str, seed: int, mi: float, complete: bool = True) -> dict:
    """A finished row of area_one <0, end, budget> (what summarise and the table read)."""
    return {"world": "area_one", "start": 0, "end": end, "budget": float(budget), "planner": planner, "seed": seed,
            "mi": mi, "cost": float(budget), "wall_s": 1.0, "path": [0, end], "complete": complete, "effort": 1}


def test_each_loss_line_tests_rl_against_the_best_baseline_by_scipy():
    """A loss is stated only where RL is not best: against the best baseline, by Welch's t-test when
    that planner is seeded and the one-sample t-test when it ran once (scipy.stats here, the
    oracle), also when RL's seeds differ by less than 1e-3; RL best or tied states none, and a tie
    counts for RL whichever planner comes first."""
    from scipy import stats

    rl_a, rl_b, ga_b = [20.0, 20.0005, 20.001], [21.0, 21.2, 21.1], [21.5, 21.3, 21.6]
    rows = ([_row(0, 30, "rl", k, v) for k, v in enumerate(rl_a)] + [_row(0, 30, "greedy", 0, 20.01)]
            + [_row(0, 30, "ga", k, v) for k, v in enumerate((19.0, 19.5))]
            + [_row(26, 30, "rl", k, v) for k, v in enumerate(rl_b)] + [_row(26, 30, "ga", k, v) for k, v in enumerate(ga_b)]
            + [_row(26, 30, "greedy", 0, 20.0)]
            + [_row(0, 35, "rl", k, 22.0) for k in range(2)] + [_row(0, 35, "ga", k, v) for k, v in enumerate((21.0, 21.5))]
            + [_row(26, 35, "brute", 0, 23.0)] + [_row(26, 35, "rl", k, 23.0) for k in range(2)])
    text = markdown_table(summarise(rows), "t")
    p1 = stats.ttest_1samp(rl_a, 20.01).pvalue
    pw = stats.ttest_ind(rl_b, ga_b, equal_var=False).pvalue
    assert 0 < p1 < 0.05 and 0 < pw < 0.05
    losses = text.split("seed-to-seed noise):\n")[1].splitlines()
    assert losses == [
        f"- area_one 0 → 0, B = 30 m: RL 20.0005 vs greedy 20.0100 ({100 * (20.0005 - 20.01) / 20.01:+.2f} %; "
        f"one-sample t-test p = {p1:.2g})",
        f"- area_one 0 → 26, B = 30 m: RL 21.1000 vs ga 21.4667 ({100 * (21.1 - 64.4 / 3) / (64.4 / 3):+.2f} %; "
        f"Welch t-test p = {pw:.2g})"]
    assert "**RL is best (or tied) in 2 of 4 configurations.**" in text
    assert "| area_one | 0 → 0 | 30 | 20.0005 ± 0.0005 | 19.2500 ± 0.3536 | **20.0100** | — |" in text  # bold: the best only
    assert "| area_one | 0 → 26 | 35 | **23.0000 ± 0.0000** | — | — | **23.0000** |" in text


def test_a_capped_brute_force_is_marked_and_not_counted_as_the_optimum():
    """A brute force stopped at its cap is marked † (and the legend says what † is) and is no
    optimum RL can equal; a complete one is, also against a single RL run. A mean over runs of
    which any was capped is capped."""
    rows = [_row(0, 40, "brute", 0, 25.0, complete=False), *(_row(0, 40, "rl", k, 25.0) for k in range(2)),
            _row(0, 30, "brute", 0, 21.0), _row(0, 30, "rl", 0, 21.0)]
    summary = summarise(rows)
    assert summary[("area_one", 0, 0, 40.0)]["brute"]["complete"] is False
    text = markdown_table(summary, "t")
    assert "| area_one | 0 → 0 | 40 | **25.0000 ± 0.0000** | **25.0000 †** |" in text
    assert "RL equals the brute-force optimum in 1 of 1 runs on the 1 configurations where brute force completed." in text
    assert "; † brute force stopped at its time cap (best walk so far, not the optimum)." in text
    text = markdown_table(summarise(rows[:3]), "t")  # every brute force capped: no optimum to equal, † still told
    assert "brute-force optimum" not in text and "† brute force stopped at its time cap" in text
    for flags in ((True, False), (False, True)):
        mixed = [_row(0, 40, "brute", k, 25.0, complete=c) for k, c in enumerate(flags)]
        assert summarise(mixed)[("area_one", 0, 0, 40.0)]["brute"]["complete"] is False


def test_rounding_is_all_a_tie_or_the_optimum_allows():
    """1e-9 relative, no more: an RL run 1e-8 below the brute-force optimum (2e-7 nats at 20, well
    past float rounding, invisible in 4 decimals) does not equal it; means that are all equal tie,
    zero included; a single planner run once is "run once", with no dangling "and"."""
    opt = 20.0
    rows = [_row(0, 30, "brute", 0, opt), _row(0, 30, "rl", 0, opt), _row(0, 30, "rl", 1, opt * (1 - 1e-8))]
    assert "RL equals the brute-force optimum in 1 of 2 runs" in markdown_table(summarise(rows), "t")
    assert best_planners({"rl": {"mean": 0.0}, "ga": {"mean": 0.0}}) == {"rl", "ga"}
    assert best_planners({"rl": {"mean": 3.0}, "greedy": {"mean": 3.0}, "rg": {"mean": 2.0}}) == {"rl", "greedy"}
    text = markdown_table(summarise([_row(0, 30, "rl", 0, 1.0), _row(0, 30, "greedy", 0, 2.0)]), "t")
    assert " seeds); greedy run once; bold: the best mean." in text


def test_runs_csv_has_one_row_per_run_in_order_with_its_values(tmp_path):
    """runs.csv: configurations in order, then the planners in the table's order, then seeds; MI to
    6 decimals, cost to 3, wall time to 2; each column holds its own value; the walk space-separated."""
    from robot_ipp.bench.paper import write_csv

    rows = [{**_row(0, 35, "greedy", 0, 1.23456789), "wall_s": 7.891, "cost": 34.56789, "path": [0, 5, 0],
             "defaults": "d1", "cpu": "CPU X", "options": {}},
            {**_row(0, 30, "rl", 1, 2.0), "defaults": "d2", "cpu": "CPU Y", "options": {"episodes": 5}},
            {**_row(0, 30, "ga", 0, 3.0), "defaults": "d3", "cpu": "CPU Z", "options": {"generations": 2}},
            {**_row(0, 30, "rl", 0, 4.0), "defaults": "d2", "cpu": "CPU Y", "options": {"episodes": 5}}]
    write_csv(tmp_path / "runs.csv", rows)
    with (tmp_path / "runs.csv").open() as fh:
        table = list(csv.DictReader(fh))
    assert [(r["budget"], r["planner"], r["seed"]) for r in table] == [("30.0", "rl", "0"), ("30.0", "rl", "1"),
                                                                       ("30.0", "ga", "0"), ("35.0", "greedy", "0")]
    g = table[-1]
    assert (g["mi"], g["cost"], g["wall_s"], g["path"]) == ("1.234568", "34.568", "7.89", "0 5 0")
    assert (g["defaults"], g["cpu"], g["effort_unit"], g["options"], g["complete"]) == ("d1", "CPU X", "evaluations", "{}", "True")
    assert json.loads(table[2]["options"]) == {"generations": 2} and table[2]["effort_unit"] == "distinct walks scored"


def test_seeds_saved_reads_the_seed_after_the_last_dash_s(tmp_path):
    """1 + the highest seed among the saved cells, also when an option's name starts with 's'
    (RL's ``stop``: "-stop0.5" comes before "-s3" in the name)."""
    from robot_ipp.bench.paper import seeds_saved

    (tmp_path / "cells").mkdir()
    assert seeds_saved(tmp_path) == 0
    cell = {"world": "area_one", "start": 0, "end": 26, "budget": 30.0, "planner": "rl", "seed": 3, "options": {"stop": 0.5}}
    (tmp_path / "cells" / f"{cell_id(cell)}.json").write_text("{}")
    assert "-stop0.5-s3" in cell_id(cell) and seeds_saved(tmp_path) == 4


def test_sweep_clock_adds_to_the_time_and_invocations_kept_before(tmp_path, monkeypatch):
    """sweep.json's wall time and invocations are sums over every invocation on the folder (a
    clock that reads 5 s and then 7.5 s: this invocation adds 2.5 s)."""
    from robot_ipp.bench import paper as paper_mod

    (tmp_path / "sweep.json").write_text(json.dumps({"bench": "paper", "wall_s": 100.0, "invocations": 3}))
    monkeypatch.setattr(paper_mod.time, "perf_counter", iter([5.0, 7.5]).__next__)
    with paper_mod.sweep_clock(tmp_path, 1, "process", "paper") as meta:
        assert (meta["wall_s"], meta["invocations"]) == (100.0, 3)
    monkeypatch.undo()
    kept = json.loads((tmp_path / "sweep.json").read_text())
    assert kept["invocations"] == 4 and kept["wall_s"] == 102.5 and kept["bench"] == "paper"


def test_plan_cells_takes_up_to_max_seeds():
    from robot_ipp.bench.paper import MAX_SEEDS, plan_cells

    assert len(plan_cells(PROFILES["quick"], ("area_one",), MAX_SEEDS, ("ga",))) == 4 * MAX_SEEDS
    with pytest.raises(UserError, match=f"--seeds must be from 1 to {MAX_SEEDS}, got {MAX_SEEDS + 1}"):
        plan_cells(PROFILES["quick"], ("area_one",), MAX_SEEDS + 1, ("ga",))


def test_a_ray_address_is_checked_only_in_the_host_port_form():
    """check_ray_address: ray://HOST:PORT is checked at HOST:PORT (passes where something listens);
    a form without a host (":PORT") is left to Ray, like "auto"."""
    import socket

    from robot_ipp.bench.runner import check_ray_address

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # nothing listens here once closed
    assert check_ray_address(f":{port}") is None
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        assert check_ray_address(f"ray://127.0.0.1:{s.getsockname()[1]}") is None


def test_run_cells_checks_the_workers_itself():
    """run_cells refuses a worker count below 1 in one line, whoever calls it (not only the CLI)."""
    from robot_ipp.bench.runner import run_cells

    with pytest.raises(UserError, match="--workers must be >= 1, got 0"):
        list(run_cells(fake_run, make_cells(PROFILES["quick"], ("area_one",))[:2], workers=0))
