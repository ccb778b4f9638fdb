"""The runs kept in the repository (benchmarks/runs: RL variants quoted in the README, and the baselines
of the paper's comparison) and the script that keeps them."""

import gzip
import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from robot_ipp.bench import paper
from robot_ipp.bench.paper import cpu_model
from robot_ipp.errors import UserError
from robot_ipp.planners import Problem, beyond_defaults, check_answer, make_options
from robot_ipp.planners.rl import torch_cpu
from robot_ipp.reward import RewardModel
from tests.conftest import BENCH, load_benchmark, v1, v2

rl_variants = load_benchmark("rl_variants")

KEPT = sorted((BENCH / "runs" / "cells").glob("*.json"))
KEPT_RL = [p for p in KEPT if json.loads(p.read_text())["planner"] == "rl"]
RERUN = sorted((BENCH / "runs").glob("*/cells/*.json"))
"""the same cells planned again on another machine (``rerun_*``: README, Reproducibility across
machines), and seeds beyond the paper's five (``more_seeds``: README, The paper's comparison)"""


def test_runs_are_kept():
    assert len(KEPT_RL) >= 4


def test_each_kept_rl_run_names_the_options_it_ran_with():
    """Every kept RL run's fingerprint is the one its options give with today's defaults: the
    runs of earlier defaults name the values they ran with (relabelled when the defaults changed,
    their fingerprints unchanged), so none is read back as a run of other options. A run whose
    label moved to a value that plans the same says so (``relabelled``)."""
    from robot_ipp.planners import options_fingerprint

    rows = [json.loads(p.read_text()) for p in KEPT_RL + RERUN]
    rows = [r for r in rows if r["planner"] == "rl"]
    assert len(rows) > 400
    for r in rows:
        assert r["defaults"] == options_fingerprint("rl", **r["options"]), paper.cell_id(r)
        assert beyond_defaults("rl", r["options"]) == r["options"]  # none named at today's default
    relabelled = [r for r in rows if "relabelled" in r]
    assert relabelled and all(r["world"] == "area_two" and r["relabelled"]["go_explore_min_steps"] == [0, 25]
                              for r in relabelled)


@pytest.fixture(scope="module")
def models(area_one, area_two):
    return {"area_one": RewardModel.for_world(area_one, "paper"), "area_two": RewardModel.for_world(area_two, "paper")}


@pytest.mark.parametrize("path", KEPT + RERUN, ids=[f"{p.parent.parent.name}/{p.stem}" for p in KEPT + RERUN])
def test_each_kept_run_is_a_valid_walk_of_its_recorded_mi(path, models):
    """The file is named by its cell; the walk is a valid answer of its configuration at its
    recorded cost, and its MI, recomputed by the direct formula, is the recorded one."""
    row = json.loads(path.read_text())
    assert path.stem == paper.cell_id(row)
    full = paper.PROFILES["full"]
    assert row["start"] == 0 and row["end"] in full.ends[row["world"]] and row["budget"] in full.budgets[row["world"]]
    if row["planner"] == "rl":
        assert row["options"]["episodes"] == full.rl_episodes[row["world"]]  # walks: episodes + polish's trials
        assert row["effort"] == row["options"]["episodes"] + row["options"].get("polish", 0)
    else:  # a baseline's kept run is exactly its bench paper cell
        same = [c for c in paper.make_cells(full, (row["world"],), seeds=max(full.seeds, row["seed"] + 1), planners=(row["planner"],))
                if (c["end"], c["budget"], c["seed"]) == (row["end"], row["budget"], row["seed"])]
        assert len(same) == 1 and same[0] == {k: row[k] for k in same[0]}
    model = models[row["world"]]
    problem = Problem(model, row["start"], row["end"], row["budget"])
    assert check_answer(problem, row["path"]) == pytest.approx(row["cost"], abs=1e-9)
    assert model.f_direct(row["path"]) == pytest.approx(row["mi"], rel=1e-9)


def test_the_baselines_of_every_configuration_are_kept():
    """Greedy and RG once and GA for 5 seeds on each of the 20 configurations, so that
    ``robot-ipp bench paper --out benchmarks/runs`` compares kept RL runs with them."""
    cells = paper.make_cells(paper.PROFILES["full"], planners=("greedy", "rg", "ga"))
    assert len(cells) == 140 and len(paper.read_back(BENCH / "runs", cells)) == 140  # read back: same options fingerprint


@pytest.mark.parametrize("stem", ["area_one-0-0-B30-greedy-s0", "area_one-0-26-B30-rg-s0",
                                  "area_one-0-26-B30-ga-generations50-s1"])
def test_a_kept_baseline_run_is_reproduced(stem):
    """The cheapest kept runs, planned again: the same walk and effort (each planner is seeded), and
    the same MI to float64 rounding (another processor's BLAS can differ in the last bits: 1e-14
    relative, seen on an AMD EPYC against the kept runs' machine)."""
    row = json.loads((BENCH / "runs" / "cells" / f"{stem}.json").read_text())
    cell = {k: row[k] for k in ("world", "start", "end", "budget", "planner", "seed", "options", "defaults")}
    again = paper.run_cell(cell)
    assert (again["path"], again["effort"]) == (row["path"], row["effort"])
    assert again["mi"] == pytest.approx(row["mi"], rel=1e-12)


def test_set_values_and_cells():
    assert rl_variants.parse_set(["go_explore=2", "go_explore_start=0.3", "go_explore_from=best", "q_noise_decay=true"]) == \
        {"go_explore": 2, "go_explore_start": 0.3, "go_explore_from": "best", "q_noise_decay": True}
    with pytest.raises(UserError, match="key=value"):
        rl_variants.parse_set(["go_explore"])
    with pytest.raises(UserError, match="'gox' is not an RL option"):
        rl_variants.make_cells("area_two", [0], [130.0], [0], {"gox": 2})
    with pytest.raises(UserError, match="'episodes' is not an RL option --set can change"):
        rl_variants.make_cells("area_two", [0], [130.0], [0], {"episodes": 10})
    with pytest.raises(UserError, match="'checkpoint_every' is not an RL option --set can change"):
        rl_variants.make_cells("area_two", [0], [130.0], [0], {"checkpoint_every": 5})  # run-only: not how it plans
    with pytest.raises(UserError, match="unknown world 'area_nine'"):
        rl_variants.make_cells("area_nine", [0], [130.0], [0], {})
    cells = rl_variants.make_cells("area_two", [0, 60], [120.0], [0, 1], {"go_explore": 3})
    assert [(c["end"], c["seed"]) for c in cells] == [(0, 0), (0, 1), (60, 0), (60, 1)]
    assert all(c["options"] == {"episodes": 10000, "go_explore": 3} for c in cells)
    # an option given at its default is left out: the cell is the defaults' own, as the kept ones are
    same = rl_variants.make_cells("area_two", [0], [120.0], [0], {"go_explore": 2, "go_explore_min_steps": 25.0, "q_noise": 0.3})
    assert same[0]["options"] == {"episodes": 10000, "q_noise": 0.3}
    # --set polish alone climbs on top of the episodes (as the CLI's --polish), and bad values are one line
    assert rl_variants.make_cells("area_one", [0], [30.0], [0], {"polish": 100})[0]["options"] == \
        {"episodes": 5000, "polish": 100, "polish_share": 0.0}
    with pytest.raises(UserError, match="not both"):
        rl_variants.make_cells("area_one", [0], [30.0], [0], {"polish": 100, "polish_share": 0.3})
    with pytest.raises(UserError, match=r"imitate_elites \(--imitate-elites\) must be an integer >= 1"):
        rl_variants.make_cells("area_one", [0], [30.0], [0], {"imitate_elites": 0})
    # the defaults are the bench paper's own cells, so those runs are shared
    mine = rl_variants.make_cells("area_one", [26], [40.0], [3], {})[0]
    theirs = [c for c in paper.make_cells(paper.PROFILES["full"], ("area_one",), planners=("rl",))
              if (c["end"], c["budget"], c["seed"]) == (26, 40.0, 3)]
    assert [mine] == theirs


def test_summary_groups_by_configuration_and_options(capsys):
    base = {"world": "area_two", "start": 0, "end": 0, "budget": 130.0, "wall_s": 1.0}
    rows = [{**base, "seed": s, "mi": m, "options": {"episodes": 10000, "go_explore": 3}} for s, m in ((1, 28.0), (0, 28.4))]
    rows.append({**base, "seed": 0, "mi": 27.9, "options": {"episodes": 10000}})
    rows.append({**base, "seed": 0, "mi": 27.5, "options": {"episodes": 10000, **v1()}})
    got = rl_variants.summarise(rows)
    assert [(e["options"], e["seeds"], e["mi"]) for e in got] == [
        ({"episodes": 10000}, [0], [27.9]), ({"episodes": 10000, "go_explore": 3}, [0, 1], [28.4, 28.0]),
        ({"episodes": 10000, **v1()}, [0], [27.5])]
    assert got[1]["mean"] == pytest.approx(28.2) and got[1]["std"] == pytest.approx(np.std([28.4, 28.0], ddof=1))
    assert math.isnan(got[0]["std"])
    rl_variants.print_summary(got)
    out = capsys.readouterr().out
    assert "(defaults)" in out and "go_explore=3" in out and "s1:28.0000" in out and "(v1 defaults)" in out


def test_summary_columns_line_up_past_a_long_options_label(capsys):
    base = {"world": "area_two", "start": 0, "end": 0, "budget": 130.0, "wall_s": 1.0, "seed": 0}
    long = {"episodes": 10000, "coverage_input": True, "imitate_elites": 4, "go_explore": 3}
    rows = [{**base, "mi": 28.1, "options": long}, {**base, "mi": 27.9, "options": {"episodes": 10000}}]
    rl_variants.print_summary(rl_variants.summarise(rows))
    lines = capsys.readouterr().out.splitlines()
    assert "coverage_input=true go_explore=3 imitate_elites=4" in lines[2]
    # the seed count sits in the same column on every row, the header's "n" above it
    n_col = lines[0].index(" n ") + 1
    assert all(line[n_col - 1:n_col + 2] == "  1" for line in lines[1:])


def test_bad_input_is_one_line_and_exit_2(capsys, tmp_path):
    with pytest.raises(SystemExit) as e:
        rl_variants.main(["run", "--world", "area_two", "--end", "0", "--budgets", "130", "--set", "gox=1",
                          "--out", str(tmp_path)])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith("rl_variants: 'gox' is not an RL option")


def test_versus_compares_a_variant_with_the_best_baseline_per_configuration():
    """Hand-made runs: the best baseline by mean (not RL's own default rows), the gap, a loss test only
    for a shortfall, ties at or above, and the count of configurations with all five seeds."""
    def stats_of(values):
        mi = np.array(values)
        return {"mean": float(mi.mean()), "std": float(mi.std(ddof=1)) if len(mi) > 1 else 0.0, "n": len(mi),
                "values": list(values)}

    summary = {("area_two", 0, 0, 130.0): {"rl": stats_of([30.0] * 5), "ga": stats_of([28.0, 28.2, 28.4, 28.1, 28.3]),
                                           "rg": stats_of([28.1])},
               ("area_two", 0, 0, 110.0): {"ga": stats_of([26.0, 26.2])},
               ("area_two", 0, 60, 100.0): {"ga": stats_of([28.4, 28.5]), "greedy": stats_of([26.0])}}
    opts = {"episodes": 10000, "go_explore": 3}
    base = {"world": "area_two", "start": 0, "wall_s": 1.0, "options": opts}
    rows = [{**base, "end": 0, "budget": 130.0, "seed": s, "mi": m} for s, m in enumerate([28.1, 28.0, 28.3, 28.2, 28.1])]
    rows += [{**base, "end": 60, "budget": 100.0, "seed": 0, "mi": 28.45},
             {**base, "end": 0, "budget": 110.0, "seed": 0, "mi": 26.3}, {**base, "end": 0, "budget": 110.0, "seed": 1, "mi": 26.5},
             {**base, "end": 0, "budget": 130.0, "seed": 0, "mi": 99.0, "options": {"episodes": 10000}},  # another variant
             {**base, "world": "area_one", "end": 0, "budget": 130.0, "seed": 0, "mi": 99.0}]  # another world
    got = rl_variants.versus(summary, rows, "area_two", {"go_explore": 3})
    assert [(e["budget"], e["best"], e["seeds"], e["at_or_above"]) for e in got] == [
        (110.0, "ga", [0, 1], True), (130.0, "ga", [0, 1, 2, 3, 4], False), (100.0, "ga", [0], True)]
    assert got[1]["gap_pct"] == pytest.approx(100 * (28.14 - 28.2) / 28.2)
    assert got[1]["test"] == paper.loss_test([28.1, 28.0, 28.3, 28.2, 28.1], [28.0, 28.2, 28.4, 28.1, 28.3]) != ""
    assert paper.loss_test([26.3, 26.5], [26.0, 26.2]) != "" and got[0]["test"] == ""  # above it: no loss to test
    assert got[2]["test"] == "" and got[2]["gap_pct"] == pytest.approx(0.0)
    table = rl_variants.versus_table(got)
    assert "| area_two 130 m tour | 0 1 2 3 4 | 28.1000, 28.0000, 28.3000, 28.2000, 28.1000 | 28.1400 ± 0.1140 | " \
           "**ga 28.2000 ± 0.1581 (5)** | -0.21 % (Welch t-test p = " in table
    assert "| area_two 100 m non-tour | 0 | 28.4500 | **28.4500** | ga 28.4500 ± 0.0707 (2) | 0.00 % |" in table
    assert table.endswith("in 2 of 3 configurations; with all 5 seeds kept, in 0 of 1.\n")
    with pytest.raises(UserError, match="no kept run of area_two with options go_explore=4"):
        rl_variants.versus(summary, rows, "area_two", {"go_explore": 4})
    with pytest.raises(UserError, match="no baseline kept for area_one <0,0,130>"):
        rl_variants.versus(summary, rows, "area_one", {"go_explore": 3})


def test_versus_of_an_unknown_option_is_one_line_and_exit_2(capsys):
    with pytest.raises(SystemExit) as e:
        rl_variants.main(["versus", "--world", "area_two", "--set", "gox=1"])
    assert e.value.code == 2
    assert capsys.readouterr().err.strip().startswith("rl_variants: 'gox' is not an RL option")


def test_a_polished_cell_is_the_hill_climb_of_the_kept_walk(models):
    """``polished``: the hill climb of the kept walk with the generator spawned from the run's seed,
    by today's rule (a run that did not climb names no climb options). Checked on a kept run whose
    walk is set to the shortest one, so that the climb rises and the two rules differ."""
    from robot_ipp.planners.local_search import CLASSIC, hill_climb
    from robot_ipp.planners.rl import RLOptions

    path = next(p for p in KEPT_RL if json.loads(p.read_text())["options"] == {"episodes": 5000, **v1()})
    row = json.loads(path.read_text())
    model = models[row["world"]]
    row = {**row, "path": model.world.shortest_path(row["start"], 1) + [row["end"]]}  # 0 -> 1 -> 0: a short tour
    row["mi"] = model.f(row["path"])
    new = rl_variants.polished(row, 50, model)
    problem = Problem(model, row["start"], row["end"], row["budget"])
    climb = hill_climb(problem, row["path"], np.random.default_rng(row["seed"]).spawn(1)[0], 50, rule=RLOptions().climb_rule())
    classic = hill_climb(problem, row["path"], np.random.default_rng(row["seed"]).spawn(1)[0], 50, rule=CLASSIC)
    assert (new["path"], new["mi"]) == (climb.path, climb.mi) and climb.steps and climb.path != classic.path
    assert new["mi"] > row["mi"]
    assert new["options"] == {**row["options"], "polish": 50} and new["derived_from"] == path.stem  # from the best walk
    assert rl_variants.polished_cell({**row, "options": {"episodes": 5000, "polish_share": 0.0}}, 50)["options"] == \
        {"episodes": 5000, "polish_share": 0.0, "polish": 50, "polish_from": "best"}  # not the default's basins
    assert paper.cell_id(new) == path.stem.replace("-polish_frombest", "-polish50-polish_frombest")  # in name order
    check_answer(problem, new["path"])


def test_polish_command_writes_each_derived_cell_once(models, tmp_path, capsys):
    import shutil

    src = next(p for p in KEPT_RL if json.loads(p.read_text())["options"] == {"episodes": 5000, **v1()})
    (tmp_path / "cells").mkdir()
    shutil.copy(src, tmp_path / "cells" / src.name)
    baseline = BENCH / "runs" / "cells" / "area_one-0-26-B30-rg-s0.json"  # not an RL run: left alone
    shutil.copy(baseline, tmp_path / "cells" / baseline.name)
    rl_variants.main(["polish", "--trials", "20", "--out", str(tmp_path)])
    derived = [p for p in (tmp_path / "cells").glob("*.json") if p.name not in (src.name, baseline.name)]
    assert len(derived) == 1 and capsys.readouterr().out.count("->") == 1
    row = json.loads(src.read_text())
    assert json.loads(derived[0].read_text())["mi"] == rl_variants.polished(row, 20, models[row["world"]])["mi"]
    stamp = derived[0].stat().st_mtime_ns
    rl_variants.main(["polish", "--trials", "20", "--out", str(tmp_path)])
    assert capsys.readouterr().out == "" and derived[0].stat().st_mtime_ns == stamp  # read back, not climbed again


def test_polish_command_derives_only_the_runs_asked_for(tmp_path, capsys):
    """--world and --set pick the kept runs to derive: --set with options, the runs of exactly
    those options; --set alone, the defaults' runs, which climb within their effort: a run that
    polished within its effort (polish_share, the default) is never derived from."""
    import shutil

    def kept(world: str, options: dict) -> Path:
        return next(p for p in KEPT_RL if p.stem.startswith(f"{world}-0-") and
                    rl_variants.variant_options(json.loads(p.read_text())["options"]) == options)

    plain, elites, two = kept("area_one", v1()), kept("area_one", v1(imitate_elites=3)), kept("area_two", v1())
    shared = kept("area_one", {})  # the defaults
    (tmp_path / "cells").mkdir()
    for src in (plain, elites, two, shared):
        shutil.copy(src, tmp_path / "cells" / src.name)

    def derived(*extra):
        rl_variants.main(["polish", "--trials", "5", "--out", str(tmp_path), *extra])
        capsys.readouterr()
        made = sorted(p.name for p in (tmp_path / "cells").glob("*-polish5-*.json"))
        for p in (tmp_path / "cells").glob("*-polish5-*.json"):
            p.unlink()
        return made

    def words(options: dict) -> list[str]:
        return [f"{k}={json.dumps(v)}" for k, v in options.items()]

    assert derived("--world", "area_one", "--set", *words(v1(imitate_elites=3))) == \
        [elites.name.replace("-polish_frombest", "-polish5-polish_frombest")]
    assert derived("--world", "area_one", "--set", *words(v1())) == [plain.name.replace("-polish_frombest", "-polish5-polish_frombest")]
    assert derived("--world", "area_one", "--set") == []  # the defaults' runs climbed already
    assert len(derived("--world", "area_one")) == 2 and len(derived()) == 3


def reclimbed_rows() -> list[tuple[Path, dict, dict]]:
    """(path, cell, the kept run it is derived from) of every kept cell derived by ``reclimb``: its
    source, in the same folder, climbed (a ``polished`` cell's source did not)."""
    out = []
    for p in KEPT_RL + RERUN:
        row = json.loads(p.read_text())
        if row["planner"] == "rl" and "derived_from" in row:
            src = json.loads((p.parent / f"{row['derived_from']}.json").read_text())
            if "polish" in src:
                out.append((p, row, src))
    return out


@pytest.mark.parametrize("group,moved_on_area_one", [("v2 + polish_shift=0.5", 1), ("(defaults)", 1)])
def test_each_reclimbed_cell_is_its_kept_runs_training_with_another_climb(models, group, moved_on_area_one):
    """Every cell derived by ``reclimb`` shares its kept run's training, the walks its climb starts
    from and the climb's trials, differs from it only in climb-only options, never ends below the
    trained answer. Two groups, each of the comparison table's 100 RL rows of the v2 defaults and the
    15 seeds beyond the paper's five: ``polish_shift=0.5`` on them, and today's defaults (the climb's
    rule of 2026-12-24 on them: the table's RL rows). Of each group, two area_one cells (one whose answer
    the change moved, and one it did not) are derived again here and give the kept cell's walk and
    winning start, and each start's MI before and after its climb (MIs to 1e-12 relative: on another
    processor, e.g. one with AVX-512, numpy rounds the last bits differently). A tour and the same
    tour driven the other way take the same samples, so their MIs differ in the last bits only, and
    which of them a climb ends at, and so which start wins, is then that processor's rounding: the
    30 m tour's seed 0 ends at its kept walk reversed, won by another start, on a Zen 5 AVX-512
    machine (2026-12-24)."""
    rows = [(p, row, src) for p, row, src in reclimbed_rows() if rl_variants.options_label(row["options"]) == group]
    assert len(rows) == 115  # the table's 100 RL rows and 15 more seeds
    assert all(rl_variants.options_label(src["options"]) == "(v2 defaults)" for _, _, src in rows)
    only = set(rl_variants.CLIMB_ONLY)
    for _, row, src in rows:
        assert {k: v for k, v in row["options"].items() if k not in only} == \
            {k: v for k, v in src["options"].items() if k not in only} and src["options"] != row["options"]
        for key in ("start_walks", "trials", "mi_before"):
            assert row["polish"][key] == src["polish"][key]
        assert (row["best_at"], row["effort"], row["seed"]) == (src["best_at"], src["effort"], src["seed"])
        assert row["mi"] >= row["polish"]["mi_before"]
    area_one = [(row, src) for _, row, src in rows if row["world"] == "area_one"]
    moved = [(row, src) for row, src in area_one if row["path"] != src["path"]]
    assert len(moved) == moved_on_area_one
    for row, src in moved[:1] + [area_one[0]]:
        changes = {k: getattr(make_options("rl", **row["options"]), k) for k in only}
        again = rl_variants.reclimbed(src, changes, models[row["world"]])
        same_kind = (cpu_model(), torch_cpu()) == (row["cpu"], row["torch_cpu"])  # the kind of machine that derived it
        if again["path"] == row["path"] or same_kind:
            assert (again["path"], again["polish"]["won"]) == (row["path"], row["polish"]["won"])
        else:  # the tie of a tour and its reverse, broken the other way (and so, maybe, by another start)
            assert row["start"] == row["end"] and again["path"] == row["path"][::-1]
        assert np.asarray(again["polish"]["starts"]) == pytest.approx(np.asarray(row["polish"]["starts"]), rel=1e-12)
        assert again["mi"] == pytest.approx(row["mi"], rel=1e-12)  # the same walk: another processor rounds its last bits
        if same_kind:  # to the last bit
            assert again["mi"] == row["mi"]


def test_reclimb_command_derives_each_cell_once_and_only_from_climb_only_changes(models, tmp_path, capsys):
    import shutil

    src = next(p for p in KEPT_RL if json.loads(p.read_text())["options"] == {"episodes": 5000, **v2()} and "B30" in p.stem)
    (tmp_path / "cells").mkdir()
    shutil.copy(src, tmp_path / "cells" / src.name)
    baseline = BENCH / "runs" / "cells" / "area_one-0-26-B30-rg-s0.json"  # not an RL run: left alone
    shutil.copy(baseline, tmp_path / "cells" / baseline.name)
    rl_variants.main(["reclimb", "--set", "polish_shift=0.5", "--out", str(tmp_path)])  # of the defaults' runs
    derived = tmp_path / "cells" / src.name.replace("-s0", "-polish_shift0.5-s0")
    assert derived.exists() and capsys.readouterr().out.count("->") == 1
    row = json.loads(src.read_text())
    assert json.loads(derived.read_text())["path"] == rl_variants.reclimbed(row, {"polish_shift": 0.5}, models["area_one"])["path"]
    stamp = derived.stat().st_mtime_ns
    rl_variants.main(["reclimb", "--set", "polish_shift=0.5", "--of", *(f"{k}={json.dumps(v)}" for k, v in v2().items()),
                      "--out", str(tmp_path)])
    rl_variants.main(["reclimb", "--set", "polish_shift=0", "--out", str(tmp_path)])  # no change: nothing derived
    assert capsys.readouterr().out == "" and derived.stat().st_mtime_ns == stamp  # read back, not climbed again
    for bad in (["--set", "imitate_elites=2"], [], ["--set", "polish_shift=2"]):
        with pytest.raises(SystemExit) as e:
            rl_variants.main(["reclimb", "--out", str(tmp_path), *bad])
        err = capsys.readouterr().err.strip()
        assert e.value.code == 2 and len(err.splitlines()) == 1 and err.startswith("rl_variants: "), err


def test_reclimb_refuses_a_run_whose_climb_does_not_replay_to_its_walk(models):
    """A kept run whose climb, replayed here, ends elsewhere (here: its tour stored the other way round,
    as if a near-tie had fallen otherwise on this processor) is one line naming where it was planned."""
    src = next(p for p in KEPT_RL if json.loads(p.read_text())["options"] == {"episodes": 5000, **v2()} and "0-0-B30" in p.stem)
    row = json.loads(src.read_text())
    row["path"] = row["path"][::-1]
    with pytest.raises(rl_variants.ReplayMismatch, match=r"not at its kept walk .* planned on .*near-tie"):
        rl_variants.reclimbed(row, {"polish_shift": 0.5}, models["area_one"])


def test_reclimb_command_derives_the_others_and_exits_2_naming_the_refused(tmp_path, capsys):
    """Of two kept runs, one whose climb does not replay to its walk (stored reversed): the other is
    derived, the refused one is said on stdout and named in the one error line, exit 2."""
    (tmp_path / "cells").mkdir()
    for stem in ("0-0-B30", "0-26-B30"):
        src = next(p for p in KEPT_RL if json.loads(p.read_text())["options"] == {"episodes": 5000, **v2()} and stem in p.stem)
        row = json.loads(src.read_text())
        if stem == "0-0-B30":
            row["path"] = row["path"][::-1]
            bad = src.stem
        (tmp_path / "cells" / src.name).write_text(json.dumps(row))
    with pytest.raises(SystemExit) as e:
        rl_variants.main(["reclimb", "--set", "polish_shift=0.5", "--out", str(tmp_path)])
    out, err = capsys.readouterr()
    assert e.value.code == 2 and len(err.strip().splitlines()) == 1 and "1 run(s) not derived" in err and bad in err
    assert out.count("->") == 1 and out.count("skipped ") == 1
    assert [p.name for p in (tmp_path / "cells").glob("*polish_shift0.5*")] == \
        ["area_one-0-26-B30-rl-episodes5000-polish_anneal0-polish_distinctFalse-polish_freshFalse-polish_shift0.5-s0.json"]


def test_compare_pairs_kept_runs_with_their_reruns(tmp_path, capsys):
    """Two kept runs of one configuration, one planned again to the same walk and one to another;
    a rerun cell that is not kept is left out, and a folder with none kept is one error line."""
    kept, rerun = tmp_path / "kept", tmp_path / "rerun"
    for d in (kept, rerun):
        (d / "cells").mkdir(parents=True)
    base = json.loads(next(p for p in KEPT_RL if p.stem.endswith("-s0") and "B30" in p.stem).read_text())
    rows = [{**base, "seed": s, "mi": 20.0 + s, "path": [0, s, 0]} for s in (0, 1)]
    for r in rows:
        (kept / "cells" / f"{paper.cell_id(r)}.json").write_text(json.dumps(r))
    again = [{**rows[0], "cpu": "X"}, {**rows[1], "mi": 22.5, "path": [0, 9, 0], "cpu": "X"},
             {**rows[1], "seed": 7, "cpu": "X"}]
    for r in again:
        (rerun / "cells" / f"{paper.cell_id(r)}.json").write_text(json.dumps(r))
    [entry] = rl_variants.compare(kept, rerun)
    assert (entry["seeds"], entry["kept"], entry["rerun"], entry["same_walk"], entry["cpu"]) == \
        ([0, 1], [20.0, 21.0], [20.0, 22.5], [True, False], ["X"])
    rl_variants.main(["compare", "--rerun", str(rerun), "--out", str(kept)])
    out = capsys.readouterr().out
    assert "1 of 2" in out and "s1:21.0000/22.5000" in out and out.rstrip().endswith("same walk in 1 of 2 runs; rerun on X")
    with pytest.raises(SystemExit) as e:
        rl_variants.main(["compare", "--rerun", str(tmp_path / "none"), "--out", str(kept)])
    assert e.value.code == 2 and capsys.readouterr().err.strip().startswith("rl_variants: no run in")


def _table_rows(text: str, strip: bool = True) -> dict[tuple[str, str, str], dict[str, str]]:
    """(world, v_s → v_t, B) -> the cells of a ``bench paper`` markdown table, bold marks dropped
    (kept with ``strip=False``)."""
    lines = text.splitlines()
    head = next(i for i, line in enumerate(lines) if line.startswith("| world | v_s → v_t | B [m] | rl |"))
    cols = [c.strip() for c in lines[head].strip("|").split("|")]
    rows: dict[tuple[str, str, str], dict[str, str]] = {}
    for line in lines[head + 2:]:
        if not line.startswith("| "):
            break
        cells = [c.strip().strip("*") if strip else c.strip() for c in line.strip("|").split("|")]
        rows[(cells[0], cells[1], cells[2])] = dict(zip(cols[3:], cells[3:]))
    return rows


def test_the_readmes_comparison_is_the_kept_runs_table_bold_counts_and_losses_included():
    """The README's comparison, from its header row to its last "Where RL loses" line, is the kept
    runs' table line for line (bold, counts, legend, losses); and its bold cells, its count of RL
    best, its brute-force optimum line and its losses are recomputed here from the kept runs' MI
    (means by numpy, 1e-9 relative ties, the t-tests by scipy.stats)."""
    rows = paper.saved_rows(BENCH / "runs", paper.PROFILES["full"])
    table = rl_variants.kept_table(paper.summarise(rows))
    readme = (BENCH.parent / "README.md").read_text()
    assert table[table.index("| world |"):] in readme
    mi: dict[tuple, dict[str, list[float]]] = {}
    complete: dict[tuple, bool] = {}
    for r in rows:
        key = (r["world"], r["start"], r["end"], r["budget"])
        mi.setdefault(key, {}).setdefault(r["planner"], []).append(r["mi"])
        if r["planner"] == "brute":
            complete[key] = r["complete"]
    bold = {k: {c for c, v in cells.items() if v.startswith("**")} for k, cells in _table_rows(readme, strip=False).items()}
    best = optimum = runs = 0
    losses = []
    for key, by in mi.items():
        means = {p: float(np.mean(v)) for p, v in by.items()}
        top = max(means.values())
        assert bold[(key[0], f"{key[1]} → {key[2]}", f"{key[3]:g}")] == {p for p, m in means.items() if m >= top * (1 - 1e-9)}
        if means["rl"] >= top * (1 - 1e-9):
            best += 1
        else:
            w = max((p for p in means if p != "rl"), key=means.get)
            if len(by[w]) > 1:
                test = f"Welch t-test p = {stats.ttest_ind(by['rl'], by[w], equal_var=False).pvalue:.2g}"
            else:
                test = f"one-sample t-test p = {stats.ttest_1samp(by['rl'], by[w][0]).pvalue:.2g}"
            losses.append(f"- {key[0]} {key[1]} → {key[2]}, B = {key[3]:g} m: RL {means['rl']:.4f} vs {w} {means[w]:.4f} "
                          f"({100 * (means['rl'] - means[w]) / means[w]:+.2f} %; {test})")
        if complete.get(key):
            optimum += sum(abs(v - by["brute"][0]) <= 1e-9 * by["brute"][0] for v in by["rl"])
            runs += len(by["rl"])
    assert len(mi) == 20 and best == 20 and (optimum, runs, sum(complete.values())) == (30, 30, 6)
    assert f"**RL is best (or tied) in {best} of 20 configurations.**" in readme
    assert f"RL equals the brute-force optimum in {optimum} of {runs} runs on the 6 configurations" in readme
    assert losses == [] and "Where RL loses" not in table


def test_table_of_an_empty_folder_is_one_line_and_exit_2(capsys, tmp_path):
    with pytest.raises(SystemExit) as e:
        rl_variants.main(["table", "--out", str(tmp_path)])
    assert e.value.code == 2
    assert capsys.readouterr().err.strip() == f"rl_variants: no kept run of the paper's comparison in {tmp_path}/cells"


RETURNS = {"imitate_elites": 3, "go_explore": 2, "go_explore_from": "elites"}
"""The RL options of the kept runs with returns to the runner-up basins (README, "Why RL misses GA's basin"),
given then as changes to the v1 defaults."""
RETURNS_TWO = {**RETURNS, "go_explore_min_steps": 25}
"""the same on area_two, as its kept runs name them: planned with go_explore_min_steps 0, relabelled
25 (today's default), which plans the same there (every budget is worth more than 25 steps)"""


def amd_epyc_runs() -> list[dict]:
    """The RL runs planned on the AMD EPYC machine: ``rerun_amd_epyc``'s, and the v2 defaults' kept
    beside the baselines (the comparison table's RL rows until 2026-12-24, whose training today's
    rows share)."""
    defaults = [r for r in rl_variants.kept_runs(BENCH / "runs") if rl_variants.options_label(r["options"]) == "(v2 defaults)"]
    assert len(defaults) == 100 and {r["cpu"] for r in defaults} == {"AMD EPYC"}
    return rl_variants.kept_runs(BENCH / "runs" / "rerun_amd_epyc") + defaults


def best_baseline_mean(summary: dict, end: int, budget: float) -> float:
    """The best mean MI of a baseline (every planner but RL) at area_two <0, end, budget>."""
    cells = summary[("area_two", 0, end, budget)]
    return cells[paper.best_baseline(cells)]["mean"]


def test_polish_within_the_effort_is_the_readmes_finding():
    """README (Benchmarks, "Why RL misses GA's basin"): with returns to the runner-up basins, seed 0
    on all ten area_two configurations, polish_share=0.4 (6000 episodes + 4000 trials) against the
    same options' 10000-episode run, the defaults' run and the best baseline's mean."""
    runs = {(r["end"], r["budget"], rl_variants.options_label(r["options"])): r["mi"]
            for r in amd_epyc_runs() if r["world"] == "area_two" and r["seed"] == 0}
    summary = rl_variants.kept_summary(BENCH / "runs")
    shared_label, full_label = (rl_variants.options_label(v1(**o)) for o in ({**RETURNS_TWO, "polish_share": 0.4}, RETURNS_TWO))
    with gzip.open(BENCH / "runs" / "probe_basin" / "control-polish_frombest-polish_share0-s0.jsonl.gz",
                   "rt") as f:  # the 120 m non-tour's 10000-episode run is the probe's (the same run, logged)
        probed = json.loads(f.read().splitlines()[-1])
    assert probed["kind"] == "result" and probed["options"] == v1(**RETURNS_TWO) and probed["episodes"] == 10000
    runs[(60, 120.0, full_label)] = probed["f"]
    above_full = wins = above_defaults = defaults_kept = 0
    for end in (0, 60):
        for budget in (100.0, 110.0, 120.0, 130.0, 140.0):
            shared = runs[(end, budget, shared_label)]
            above_full += shared > runs[(end, budget, full_label)]
            wins += shared >= best_baseline_mean(summary, end, budget)
            if (end, budget, "(v1 defaults)") in runs:
                defaults_kept += 1
                above_defaults += shared > runs[(end, budget, "(v1 defaults)")]
    assert (above_full, wins, above_defaults, defaults_kept) == (5, 5, 7, 8)


def test_area_one_with_polish_within_the_effort_is_the_readmes_finding():
    """README (the same section): on area_one, E = 3 with polish_share=0.4 (returns off there), seeds
    0-4: how many seeds end at the best walk known (RG's walk, or brute force's optimum at the 40 m
    non-tour), against the defaults' and E = 3's runs on the same machine."""
    best = {(0, 50.0): 29.2666, (26, 45.0): 28.6334, (26, 40.0): 26.5638, (26, 50.0): 30.4745}
    label = rl_variants.options_label(v1(**RETURNS, go_explore_min_steps=25, polish_share=0.4))
    runs: dict = {}
    for r in amd_epyc_runs():
        if r["world"] == "area_one" and (r["end"], r["budget"]) in best:
            runs.setdefault((r["end"], r["budget"], rl_variants.options_label(r["options"])), {})[r["seed"]] = r["mi"]

    def at_best(end, budget, options):
        got = runs[(end, budget, options)]
        assert sorted(got) == [0, 1, 2, 3, 4]
        return sum(round(mi, 4) == best[(end, budget)] for mi in got.values())

    assert [at_best(e, b, label) for e, b in best] == [5, 5, 4, 4]
    assert [at_best(e, b, "(v1 defaults)") for e, b in best] == [4, 5, 2, 3]
    assert [at_best(e, b, "v1 + imitate_elites=3") for e, b in best] == [3, 5, 5, 4]
    summary = rl_variants.kept_summary(BENCH / "runs")
    assert best[(0, 50.0)] == round(summary[("area_one", 0, 0, 50.0)]["rg"]["mean"], 4)
    assert best[(26, 45.0)] == round(summary[("area_one", 0, 26, 45.0)]["rg"]["mean"], 4)
    assert best[(26, 40.0)] == round(summary[("area_one", 0, 26, 40.0)]["brute"]["mean"], 4)
    means = [round(float(np.mean(list(runs[(26, 50.0, o)].values()))), 4) for o in (label, "(v1 defaults)")]
    assert means == [30.4696, 30.4432] and means[0] > summary[("area_one", 0, 26, 50.0)]["ga"]["mean"]


def test_polish_from_elites_is_the_readmes_finding():
    """README (Benchmarks, "Why RL misses GA's basin"): polish_from="elites" against the climb from
    the best walk alone after the same training (same options but polish_from, same seed: the
    climb's generator is spawned before training), in every kept pair on area_two: higher, equal,
    lower; how often a runner-up basin's climb won; and at or above the best baseline's mean."""
    returns = {**RETURNS_TWO, "polish_share": 0.4}
    alone, elites = (rl_variants.options_label(v1(**o)) for o in (returns, {**returns, "polish_from": "elites"}))
    assert elites == "(v2 defaults)"
    runs = {(r["end"], r["budget"], r["seed"], rl_variants.options_label(r["options"])): r
            for r in amd_epyc_runs() if r["world"] == "area_two"}
    summary = rl_variants.kept_summary(BENCH / "runs")
    pairs = sorted(k[:3] for k in runs if k[3] == elites and (*k[:3], alone) in runs)
    gaps = [runs[(*k, elites)]["mi"] - runs[(*k, alone)]["mi"] for k in pairs]
    for k in pairs:
        climb = runs[(*k, elites)]["polish"]
        assert climb["trials"] == 4000 and len(climb["starts"]) == 3 and climb["starts"][climb["won"]][1] == runs[(*k, elites)]["mi"]
    runner_up = sum(runs[(*k, elites)]["polish"]["won"] > 0 for k in pairs)

    def wins(label):
        return sum(runs[(*k, label)]["mi"] >= best_baseline_mean(summary, k[0], k[1]) for k in pairs)

    counts = (len(pairs), sum(g > 1e-9 for g in gaps), sum(abs(g) <= 1e-9 for g in gaps), sum(g < -1e-9 for g in gaps))
    assert counts == (14, 3, 6, 5) and runner_up == 4 and (wins(elites), wins(alone)) == (8, 7)
    assert min(gaps) / runs[pairs[gaps.index(min(gaps))] + (alone,)]["mi"] > -0.0009  # "lower by less than 0.09 %"


def test_polish_from_elites_five_seeds_on_area_twos_losses_are_the_readmes():
    """README ("Five seeds on area_two's four losses"): polish_from="elites" with the returns, seeds 0-4
    of the four area_two configurations the table's RL loses to GA: each mean, which are below GA's
    5-seed mean, and the Welch t-test's p against GA's seeds."""
    label = rl_variants.options_label(v1(**RETURNS_TWO, polish_share=0.4, polish_from="elites"))
    summary = rl_variants.kept_summary(BENCH / "runs")
    by_seed: dict = {}
    for r in amd_epyc_runs():
        if r["world"] == "area_two" and rl_variants.options_label(r["options"]) == label:
            by_seed.setdefault((r["end"], r["budget"]), {})[r["seed"]] = r["mi"]
    readme = {(0, 120.0): (27.3704, 0.29), (0, 130.0): (28.3170, 0.74), (60, 100.0): (28.4784, 0.15),
              (60, 120.0): (29.9845, 0.89)}
    for (end, budget), (mean, p) in readme.items():
        mi = np.array([m for _, m in sorted(by_seed[(end, budget)].items())])
        assert sorted(by_seed[(end, budget)]) == [0, 1, 2, 3, 4] and round(float(mi.mean()), 4) == mean
        ga = summary[("area_two", 0, end, budget)]["ga"]
        assert ga["n"] == 5 and (mean < ga["mean"]) == ((end, budget) in {(0, 130.0), (60, 120.0)})
        welch = stats.ttest_ind_from_stats(mi.mean(), mi.std(ddof=1), 5, ga["mean"], ga["std"], 5, equal_var=False)
        assert round(float(welch.pvalue), 2) == p


CANDIDATE = {**RETURNS, "polish_share": 0.4, "polish_from": "elites"}
"""the candidate for the RL defaults (README, "The candidate on every configuration"), with
``go_explore_min_steps=25``, which keeps its returns off on area_one: since 2026-12-18 the defaults"""


def test_the_readmes_candidate_tables_are_versus_of_the_kept_runs():
    """README ("The candidate on every configuration"): each world's table and count is
    ``rl_variants.py versus`` of the kept runs, to the last digit. The candidate is now the defaults,
    so these are the comparison table's RL rows too."""
    readme = (BENCH.parent / "README.md").read_text()
    section = readme[readme.index("**The candidate on every configuration"):]
    section = section[:section.index("**How much of an answer is the climb's luck")]
    summary = rl_variants.kept_summary(BENCH / "runs")
    rows = amd_epyc_runs()
    for world in ("area_one", "area_two"):
        options = v1(**CANDIDATE, go_explore_min_steps=25)
        assert options == v2()  # the v2 defaults (the v1 defaults' climb was the classic one)
        table = rl_variants.versus_table(rl_variants.versus(summary, rows, world, options))
        assert table in section, world


LOSSES = (("area_one", 26, 40.0), ("area_two", 0, 130.0), ("area_two", 60, 120.0))
"""the three configurations the defaults lose in the comparison table (README)"""


def more_seeds_lines(label: str = "(defaults)") -> list[str]:
    """For each of ``LOSSES``: RL (the runs ``rl_variants.options_label`` calls ``label``) and GA over
    every kept seed (the table's 0-4 and ``more_seeds``' 5-9), as the README's lines ("Seeds beyond
    the paper's five")."""
    rows = [r for r in rl_variants.kept_runs(BENCH / "runs") + rl_variants.kept_runs(BENCH / "runs" / "more_seeds")
            if rl_variants.options_label(r["options"]) == label]
    ga = [json.loads(p.read_text()) for folder in (BENCH / "runs", BENCH / "runs" / "more_seeds")
          for p in sorted((folder / "cells").glob("*-ga-*.json"))]
    def of(runs, config):
        got = {r["seed"]: r["mi"] for r in runs if (r["world"], r["end"], r["budget"]) == config}
        return np.array([got[s] for s in sorted(got)])

    lines = []
    for world, end, budget in LOSSES:
        rl, g = of(rows, (world, end, budget)), of(ga, (world, end, budget))
        with warnings.catch_warnings():  # ten RL seeds at one optimum: scipy warns of their zero variance
            warnings.filterwarnings("ignore", "Precision loss occurred in moment calculation", RuntimeWarning)
            welch = stats.ttest_ind(rl, g, equal_var=False)
        kind = "tour" if end == 0 else "non-tour"
        lines.append(f"{world} {budget:g} m {kind}: RL {rl.mean():.4f} ± {rl.std(ddof=1):.4f} ({len(rl)} seeds), "
                     f"GA {g.mean():.4f} ± {g.std(ddof=1):.4f} ({len(g)} seeds), {100 * (rl.mean() - g.mean()) / g.mean():+.2f} %, "
                     f"Welch p = {welch.pvalue:.2f}")
    return lines


def test_seeds_beyond_the_papers_five_are_the_readmes():
    """README (The paper's comparison, "Seeds beyond the paper's five"): each line, from the kept runs."""
    readme = (BENCH.parent / "README.md").read_text()
    for label in ("(defaults)", "(v2 defaults)", "v2 + polish_shift=0.5"):  # today's, the v2 defaults, and theirs shifted
        for line in more_seeds_lines(label):
            assert line in readme, line
