import json
import re
from pathlib import Path

import numpy as np
import pytest
import torch

from robot_ipp.cli import main
from robot_ipp.planners.rl import load_checkpoint
from robot_ipp.reward import RewardModel, world_kernel
from tests.conftest import small_spec, write_world

PLAN_KEYS = {"planner", "world", "start", "end", "budget", "path", "mi", "cost", "episodes", "wall_s", "seed"}


def run(capsys, *argv):
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def test_plan_rl_json_contract_and_files(capsys, tmp_path, area_one):
    out = tmp_path / "run" / "plan.json"
    rc, text, err = run(capsys, "plan", "--world", "area_one", "--start", "0", "--end", "0", "--budget", "20",
                        "--planner", "rl", "--episodes", "100", "--seed", "1", "--out", str(out), "--json", "--quiet")
    assert rc == 0, err
    plan = json.loads(text)
    assert PLAN_KEYS <= set(plan)
    assert plan["planner"] == "rl" and plan["seed"] == 1
    assert (plan["episodes"], plan["polish"]["trials"], plan["effort"]) == (60, 40, 100)  # the default climb: 0.4 of the effort
    assert 0 < plan["climb_s"] < plan["wall_s"]  # the climb's share of the run's time
    assert plan["path"][0] == 0 and plan["path"][-1] == 0 and plan["cost"] <= 20 + 1e-9
    assert area_one.check_path(plan["path"]) == pytest.approx(plan["cost"])
    assert plan["mi"] == pytest.approx(RewardModel.for_world(area_one, "paper").f_direct(plan["path"]), rel=1e-9)
    assert json.loads(out.read_text()) == plan
    curve = (tmp_path / "run" / "plan.curve.csv").read_text().splitlines()
    assert curve[0] == "epoch,episodes,avg_reward,valid_frac,best_mi,epsilon,wall_s" and len(curve) == 2  # 1 epoch of 50
    png = tmp_path / "curves.png"
    rc, _, err = run(capsys, "curves", str(tmp_path / "run"), "--out", str(png))
    assert rc == 0, err
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_plan_brute_and_progress_bar(capsys):
    rc, text, err = run(capsys, "plan", "--world", "area_one", "--start", "0", "--end", "26", "--budget", "20",
                        "--planner", "brute", "--json")
    assert rc == 0
    plan = json.loads(text)
    assert plan["complete"] is True and plan["walks"] == 48
    rc, text, err = run(capsys, "plan", "--world", "area_one", "--start", "0", "--end", "0", "--budget", "15",
                        "--planner", "ga", "--generations", "3", "--population", "10", "--json")
    assert rc == 0 and "3/3" in err
    assert "walk/s" in err and "ep/s" not in err  # a baseline's bar counts walks, an RL plan's episodes


def test_plan_checkpoint_and_resume(capsys, tmp_path):
    """A resumed plan records the seed its run began with (a resumed run draws from its checkpoint,
    whatever --seed says), and says so when --seed differs; a checkpoint from before the seed was
    kept records --seed."""
    ck = str(tmp_path / "ck.pt")
    common = ["plan", "--world", "area_one", "--start", "0", "--end", "0", "--budget", "20", "--quiet", "--json"]
    rc, text, err = run(capsys, *common, "--episodes", "40", "--checkpoint", ck, "--seed", "3")
    assert rc == 0, err
    assert json.loads(text)["seed"] == 3 and err == ""
    rc, text, err = run(capsys, *common, "--episodes", "80", "--resume", ck, "--checkpoint", ck)
    assert rc == 0, err
    plan = json.loads(text)
    assert plan["episodes"] == 80 and plan["seed"] == 3
    assert err.strip() == (f"robot-ipp: the run resumed from {ck} began with --seed 3; the plan records that seed "
                           "(a resumed run draws from its checkpoint, not from --seed 0)")
    rc, text, err = run(capsys, *common, "--episodes", "80", "--resume", ck, "--seed", "3")
    assert rc == 0 and json.loads(text)["seed"] == 3 and err == ""
    blob = load_checkpoint(ck)
    del blob["seed"]  # as a checkpoint written before the seed was kept
    torch.save(blob, ck)
    rc, text, err = run(capsys, *common, "--episodes", "80", "--resume", ck, "--seed", "5")
    assert rc == 0 and json.loads(text)["seed"] == 5 and err == ""


def test_plan_rl_polish_records_the_climb(capsys, area_one):
    """--polish N (alone: on top of the episodes): the plan carries the trials, the MI before the climb
    (the same run without it: --polish-share 0) and the accepted steps; its MI is the walk's and
    never below the unpolished run's."""
    common = ["plan", "--world", "area_one", "--start", "0", "--end", "26", "--budget", "30", "--episodes", "60",
              "--seed", "4", "--quiet", "--json"]
    rc, text, err = run(capsys, *common, "--polish-share", "0")
    assert rc == 0, err
    plain = json.loads(text)
    rc, text, err = run(capsys, *common, "--polish", "300")
    assert rc == 0, err
    plan = json.loads(text)
    assert "polish" not in plain and plan["polish"]["trials"] == 300 and plan["polish"]["mi_before"] == plain["mi"]
    assert plan["mi"] > plain["mi"] and plan["mi"] == plan["polish"]["steps"][-1][1]
    assert plan["mi"] == pytest.approx(RewardModel.for_world(area_one, "paper").f_direct(plan["path"]), rel=1e-9)
    rc, text, err = run(capsys, *common, "--episodes", "100", "--polish-share", "0.4")  # the last --episodes counts
    assert rc == 0, err
    shared = json.loads(text)  # 60 episodes trained (the run above), then the 40 trials taken from the 100
    assert shared["episodes"] == 60 and shared["polish"]["trials"] == 40 and shared["polish"]["mi_before"] == plain["mi"]
    assert (plain["effort"], plan["effort"], shared["effort"]) == (60, 360, 100)  # walks: episodes + trials
    rc, text, err = run(capsys, *common, "--polish", "300", "--polish-shift", "0.5")  # half the trials shifts
    assert rc == 0, err
    shifted = json.loads(text)["polish"]
    assert shifted["mi_before"] == plain["mi"] and shifted["steps"] != plan["polish"]["steps"]  # the option reached the climb
    # the climb's rule: today's by default, the classic climb with the three flags (each the hill climb of
    # the trained answer with the run's spawned generator, recomputed here)
    from robot_ipp.planners import Problem
    from robot_ipp.planners.local_search import CLASSIC, hill_climb
    from robot_ipp.planners.rl import RLOptions

    problem = Problem(RewardModel.for_world(area_one, "paper"), 0, 26, 30.0)
    best = [*common, "--polish", "300", "--polish-from", "best"]  # one climb, from the trained answer
    rc, text, err = run(capsys, *best)
    assert rc == 0, err
    today = json.loads(text)
    rc, text, err = run(capsys, *best, "--no-polish-fresh", "--no-polish-distinct", "--polish-anneal", "0")
    assert rc == 0, err
    classic = json.loads(text)
    for got, rule in ((today, RLOptions().climb_rule()), (classic, CLASSIC)):
        again = hill_climb(problem, plain["path"], np.random.default_rng(4).spawn(1)[0], 300, rule=rule)
        assert (got["path"], got["polish"]["steps"]) == (again.path, [list(t) for t in again.steps])
    assert classic["polish"]["steps"] != today["polish"]["steps"]
    rc, text, err = run(capsys, *common, "--polish", "300", "--imitate-elites", "3", "--polish-from", "elites")
    assert rc == 0, err
    basins = json.loads(text)["polish"]  # the best walk's climb first, then the runner-up basins'
    assert 1 <= len(basins["starts"]) <= 3 and basins["starts"][basins["won"]][1] == json.loads(text)["mi"]


def test_plan_rl_imitate_elites_and_go_explore_reach_the_planner(capsys, tmp_path):
    """--imitate-elites N and --go-explore N are the RL options: the checkpoint records them (the
    defaults 3 and 2 otherwise) and keeps the basins' walks."""
    from robot_ipp.planners.rl import load_checkpoint

    for extra, (elites, returns) in (((), (3, 2)), (("--imitate-elites", "2", "--go-explore", "0"), (2, 0))):
        ck = tmp_path / f"el{elites}.pt"
        rc, text, err = run(capsys, "plan", "--world", "area_one", "--start", "0", "--end", "26", "--budget", "25",
                            "--episodes", "60", "--quiet", "--json", "--polish-share", "0", *extra, "--checkpoint", str(ck))
        assert rc == 0, err
        blob = load_checkpoint(ck)
        assert (blob["options"]["imitate_elites"], blob["options"]["go_explore"]) == (elites, returns)
        assert 2 <= len(blob["elites"]) <= elites and blob["elites"][0][1] == json.loads(text)["path"]


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--start", "0", "--end", "26", "--budget", "10"], "no path from 0 to 26 within 10 m"),
        (["--start", "0", "--end", "99", "--budget", "50"], "end vertex 99 is not in world"),
        (["--start", "-1", "--end", "0", "--budget", "50"], "start vertex -1 is not in world"),
        (["--start", "0", "--end", "0", "--budget", "20", "--planner", "astar"], "unknown planner 'astar'"),
        (["--start", "0", "--end", "0", "--budget", "20", "--episodes", "0"], "episodes (--episodes) must be >= 1"),
        (["--start", "0", "--end", "0", "--budget", "20", "--resume", "/nonexistent.pt"], "does not exist"),
        (["--start", "0", "--end", "0", "--budget", "20", "--polish", "-5"], "polish (--polish) must be an integer >= 0"),
        (["--start", "0", "--end", "0", "--budget", "20", "--polish-share", "1"], "polish_share (--polish-share) must be in [0, 1)"),
        (["--start", "0", "--end", "0", "--budget", "20", "--imitate-elites", "0"], "imitate_elites (--imitate-elites) must be an integer >= 1"),
        (["--start", "0", "--end", "0", "--budget", "20", "--polish", "9", "--polish-share", "0.3"],
         "not both: polish_share is 0.3; set it to 0"),
        (["--start", "0", "--end", "0", "--budget", "20", "--go-explore", "-1"], "go_explore (--go-explore) must be an integer >= 0"),
        (["--start", "0", "--end", "0", "--budget", "20", "--polish-from", "all"], "--polish-from: invalid choice: 'all'"),
        (["--start", "0", "--end", "0", "--budget", "20", "--polish-shift", "2"], "polish_shift (--polish-shift) must be in [0, 1]"),
        (["--start", "0", "--end", "0", "--budget", "20", "--polish-anneal", "-1"],
         "polish_anneal (--polish-anneal) must be >= 0 and finite"),
        (["--start", "0", "--end", "0", "--budget", "20", "--polish-anneal", "inf"],
         "polish_anneal (--polish-anneal) must be >= 0 and finite"),
    ],
)
def test_plan_bad_input(capsys, argv, message):
    rc, out, err = run(capsys, "plan", "--world", "area_one", "--quiet", *argv)
    assert rc == 2 and message in err and len(err.strip().splitlines()) == 1


FOREIGN_OPTIONS = [
    (["--planner", "greedy", "--population", "1"], "--population (ga) is not an option of the greedy planner; drop it"),
    (["--planner", "ga", "--episodes", "10", "--depth", "3"], "--episodes (rl, rl-naive), --depth (rg) are not options of the ga planner; drop them"),
    (["--planner", "brute", "--generations", "5"], "--generations (ga) is not an option of the brute planner"),
    (["--planner", "rg", "--time-limit", "5"], "--time-limit (brute) is not an option of the rg planner"),
    (["--planner", "rl", "--time-limit", "5"], "--time-limit (brute) is not an option of the rl planner"),
    (["--planner", "rl-naive", "--split-step", "1"], "--split-step (rg) is not an option of the rl-naive planner"),
    (["--planner", "policy", "--episodes", "10"], "--episodes (rl, rl-naive) is not an option of the policy planner"),
    (["--planner", "greedy", "--device", "cpu"], "--device (rl, rl-naive, policy) is not an option of the greedy planner"),
]
PLAN_ONLY_FOREIGN = [  # the climb's rule is a flag of plan's alone (run plans with the defaults' climb)
    (["--planner", "ga", "--no-polish-fresh"], "--polish-fresh (rl, rl-naive) is not an option of the ga planner"),
    (["--planner", "policy", "--polish-anneal", "0.1"], "--polish-anneal (rl, rl-naive) is not an option of the policy planner"),
]


@pytest.mark.parametrize("command, argv, message", [("plan", *c) for c in FOREIGN_OPTIONS + PLAN_ONLY_FOREIGN]
                         + [("run", *c) for c in FOREIGN_OPTIONS if "--time-limit" not in c[0]])  # run has no --time-limit
def test_an_option_of_another_planner_is_refused_not_ignored(capsys, tmp_path, command, argv, message):
    """Options the chosen planner has not are one line and exit 2 before any work, in `plan` and
    in `run`; nothing is written."""
    where = ["--out-dir", str(tmp_path / "runs")] if command == "run" else ["--out", str(tmp_path / "plan.json")]
    rc, out, err = run(capsys, command, "--world", "area_one", "--start", "0", "--end", "0", "--budget", "20", "--quiet",
                       *argv, *where)
    assert rc == 2 and out == "" and err.count("\n") == 1 and message in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("argv, message", [
    (["--planner", "policy", "--init-from", "IN", "--out", "IN"], "--out IN is the input itself (--init-from)"),
    (["--planner", "rl", "--episodes", "20", "--init-from", "IN", "--checkpoint", "IN"],
     "--checkpoint IN is the input itself (--init-from)"),
    (["--planner", "rl", "--episodes", "20", "--resume", "IN", "--out", "IN"], "--out IN is the input itself (--resume)"),
    (["--planner", "rl", "--episodes", "20", "--checkpoint", "OUT", "--out", "OUT"], "--out and --checkpoint name the same file"),
    (["--planner", "rl", "--episodes", "20", "--checkpoint", "CURVE", "--out", "OUT"],
     "its learning curve and --checkpoint name the same file"),
])
def test_plan_never_writes_one_file_over_another_of_the_same_command(capsys, tmp_path, argv, message):
    """An output naming the checkpoint or policy a plan starts from, or two outputs naming one
    file: one line, exit 2, the input byte for byte as it was."""
    given = tmp_path / "in.pt"
    given.write_bytes(b"a trained policy")
    subs = {"IN": str(given), "OUT": str(tmp_path / "x.json"), "CURVE": str(tmp_path / "x.curve.csv")}
    rc, out, err = run(capsys, "plan", "--world", "area_one", "--start", "0", "--end", "0", "--budget", "20", "--quiet",
                       *[subs.get(a, a) for a in argv])
    assert rc == 2 and out == "" and err.count("\n") == 1
    assert message.replace("IN", str(given)) in err
    assert given.read_bytes() == b"a trained policy" and sorted(p.name for p in tmp_path.iterdir()) == ["in.pt"]


def test_a_plan_without_a_curve_removes_an_earlier_plans_curve(capsys, tmp_path):
    """Re-planning into the same --out with a planner that keeps no curve: the old curve goes,
    so `curves` never labels an RL curve with the greedy plan now beside it."""
    out = tmp_path / "p.json"
    common = ["plan", "--world", "area_one", "--start", "0", "--end", "0", "--budget", "20", "--quiet", "--out", str(out)]
    assert run(capsys, *common, "--planner", "rl", "--episodes", "300")[0] == 0
    assert (tmp_path / "p.curve.csv").is_file()
    assert run(capsys, *common, "--planner", "greedy")[0] == 0
    assert not (tmp_path / "p.curve.csv").exists() and json.loads(out.read_text())["planner"] == "greedy"


def test_a_plans_world_folder_is_absolute(capsys, tmp_path, monkeypatch):
    """A world given by a relative path is written as an absolute world_dir, so the plan reads
    the same world from any other folder (it used to fall back on the shipped world of its name)."""
    from robot_ipp.planners import plan_world
    from tests.conftest import small_spec, write_world

    monkeypatch.chdir(tmp_path)
    write_world(tmp_path / "w", small_spec(name="area_one"))  # a shipped world's name, another world
    assert run(capsys, "plan", "--world", "w", "--start", "0", "--end", "3", "--budget", "6", "--planner", "greedy",
               "--quiet", "--out", "p.json")[0] == 0
    plan = json.loads((tmp_path / "p.json").read_text())
    assert plan["world_dir"] == str(tmp_path / "w")
    (tmp_path / "elsewhere").mkdir()
    monkeypatch.chdir(tmp_path / "elsewhere")
    assert plan_world(plan).root == tmp_path / "w" and plan_world(plan).n_vertices == 4


def test_check_plan_refuses_a_path_not_from_start_to_end_and_a_folder_of_another_world():
    """check_plan: area_one's 20 m tour from 0 to 0 passes; the same plan claiming another start
    or end is refused, as is one whose world_dir holds another world than the one it names."""
    from robot_ipp.errors import UserError
    from robot_ipp.planners import check_plan
    from robot_ipp.world import WORLDS_DIR

    plan = {"planner": "brute", "world": "area_one", "start": 0, "end": 0, "budget": 20.0,
            "path": [0, 1, 3, 4, 7, 6, 5, 2, 0], "mi": 17.76}
    world, path = check_plan(plan, "p.json")
    assert world.name == "area_one" and path == plan["path"]
    for over, message in (({"end": 1}, "p.json: the path does not run from start 0 to end 1"),
                          ({"start": 2}, "p.json: the path does not run from start 2 to end 0"),
                          ({"world_dir": str(WORLDS_DIR / "area_two")},
                           "the plan is for world 'area_one', but its folder holds world 'area_two'")):
        with pytest.raises(UserError) as e:
            check_plan({**plan, **over}, "p.json")
        assert str(e.value) == message


def test_plan_options_are_every_planner_flag_of_the_parser():
    """cmd_plan passes PLAN_OPTIONS on to the planner (and checks them): every flag of `plan` that
    is no flag of the problem or the output is in it, and every entry is some planner's option."""
    from dataclasses import fields

    from robot_ipp.cli import build_parser
    from robot_ipp.planners import PLAN_OPTIONS, REGISTRY

    ns = build_parser().parse_args(["plan", "--world", "w", "--start", "0", "--end", "0", "--budget", "1"])
    not_planner = {"cmd", "func", "world", "start", "end", "budget", "planner", "seed", "out", "json", "quiet", "kernel"}
    assert set(vars(ns)) - not_planner == set(PLAN_OPTIONS)
    every = {f.name for spec in REGISTRY.values() for f in fields(spec.load()[1])}
    assert set(PLAN_OPTIONS) <= every


def test_curves_bad_input(capsys, tmp_path):
    rc, _, err = run(capsys, "curves", str(tmp_path), "--out", str(tmp_path / "c.png"))
    assert rc == 2 and "no learning curve" in err
    bad = tmp_path / "x.curve.csv"
    header = "epoch,episodes,avg_reward,valid_frac,best_mi,epsilon,wall_s\n"
    for text in ("epoch,avg_reward\n1,abc\n", "", "garbage\n", header, "epoch,avg_reward\n1,2\n", header + "1,2,3\n"):
        bad.write_text(text)  # bad numbers, empty, no header, no rows, missing columns, a short row
        rc, _, err = run(capsys, "curves", str(bad), "--out", str(tmp_path / "c.png"))
        assert rc == 2 and "not a learning-curve CSV" in err and err.count("\n") == 1, text
    assert not (tmp_path / "c.png").exists()
    bad.write_text(header + "1,50,0.5,1.0,20.5,0.3,1.2\n")
    assert run(capsys, "curves", str(bad), "--out", str(tmp_path / "c.png"))[0] == 0 and (tmp_path / "c.png").is_file()


def test_progress_bar_shows_rate_and_best_mi(capsys):
    rc, _, err = run(capsys, "plan", "--world", "area_one", "--start", "0", "--end", "0", "--budget", "15",
                     "--episodes", "30")
    assert rc == 0
    assert "ep/s" in err and "best_mi=" in err and "30/30" in err
    # the bar's first line already knows the total: no "0ep [00:00, ?ep/s]" line without one
    first = next(line for line in err.replace("\r", "\n").splitlines() if "ep" in line)
    assert "/" in first.split("|")[-1].split("[")[0], first


def test_ctrl_c_checkpoints_and_exits_130(tmp_path):
    """SIGINT mid-training: the run stops at the next round, writes a loadable checkpoint, exits 130."""
    import signal
    import subprocess
    import sys
    import threading
    import time

    from tests.conftest import REPO

    ck = tmp_path / "ck.pt"
    out = tmp_path / "plan.json"
    proc = subprocess.Popen([sys.executable, "-m", "robot_ipp.cli", "plan", "--world", "area_one", "--start", "0", "--end", "0",
                             "--budget", "30", "--episodes", "100000", "--checkpoint", str(ck), "--out", str(out)],
                            cwd=REPO, stderr=subprocess.PIPE, text=True)
    seen: list[str] = []
    reader = threading.Thread(target=lambda: seen.extend(iter(lambda: proc.stderr.read(1), "")), daemon=True)
    reader.start()
    deadline = time.time() + 120  # SIGINT once training shows on the bar (imports take a while on a loaded machine)
    while time.time() < deadline and proc.poll() is None and "/60000" not in "".join(seen):  # 0.6 N trained first
        time.sleep(0.2)
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=120)
    reader.join(timeout=10)
    err = "".join(seen)
    assert proc.returncode == 130, err
    assert "interrupted after" in err and "--resume" in err and "Traceback" not in err
    from robot_ipp.planners.rl import load_checkpoint

    blob = load_checkpoint(ck)
    assert 0 < blob["counters"]["episodes"] < 100000
    assert not out.exists()  # no half-finished plan is written


def test_a_checkpoint_resumes_only_under_its_own_planner(capsys, tmp_path):
    """A run of rl resumed as rl-naive went on exploring as rl and wrote "planner": "rl-naive"."""
    ck = tmp_path / "ck.pt"
    rc, _, err = run(capsys, "plan", "--world", "area_one", "--start", "0", "--end", "0", "--budget", "15", "--episodes",
                     "20", "--polish-share", "0", "--checkpoint", str(ck), "--quiet")
    assert rc == 0, err
    rc, _, err = run(capsys, "plan", "--world", "area_one", "--start", "0", "--end", "0", "--budget", "15", "--planner",
                     "rl-naive", "--resume", str(ck), "--quiet", "--out", str(tmp_path / "p.json"))
    assert rc == 2 and err.count("\n") == 1
    assert f"checkpoint {ck} is a run of constrained exploration; resume it with --planner rl" in err
    assert not (tmp_path / "p.json").exists()


def test_curves_of_a_missing_file_or_a_folder_named_as_a_curve_is_one_line(capsys, tmp_path):
    """A run given that is no file (a typo), or a run folder whose *.curve.csv is a folder: the
    line says no learning curve is there and what to pass, not the system's error."""
    missing = tmp_path / "typo.curve.csv"
    run_dir = tmp_path / "run"
    (run_dir / "x.curve.csv").mkdir(parents=True)
    for item in (missing, run_dir):
        rc, out, err = run(capsys, "curves", str(item), "--out", str(tmp_path / "c.png"))
        assert (rc, out) == (2, "")
        assert err == (f"robot-ipp: error: no learning curve (*.curve.csv) in {item}; pass run folders written by "
                       "`robot-ipp plan --out`\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_plan_json_fields_are_the_problem_the_walk_and_the_world(capsys, tmp_path, area_one):
    """A greedy plan of a world given by its folder: the world's name (not the path given), the
    absolute folder, start and end as given, the kernel preset (the world's default when none is
    given), n_samples = cost / d + 1 on area_one's 2.5 m grid, the greedy's evaluations (its
    effort), and the time it took; the text names the same and the file written."""
    from robot_ipp.world import WORLDS_DIR

    out = tmp_path / "p.json"
    common = ["plan", "--world", str(WORLDS_DIR / "area_one"), "--start", "0", "--end", "26", "--budget", "25",
              "--planner", "greedy", "--quiet", "--out", str(out)]
    rc, text, err = run(capsys, *common)
    assert rc == 0, err
    plan = json.loads(out.read_text())
    assert (plan["world"], plan["world_dir"], plan["start"], plan["end"], plan["budget"]) == (
        "area_one", str(WORLDS_DIR / "area_one"), 0, 26, 25.0)
    assert plan["path"][0] == 0 and plan["path"][-1] == 26
    assert plan["kernel"] == {"preset": "paper", **world_kernel(area_one, "paper").to_json()}
    assert plan["n_samples"] == len(RewardModel.for_world(area_one, "paper").samples(plan["path"]))
    assert plan["n_samples"] == round(plan["cost"] / 0.5) + 1 and len(plan["path"]) < plan["n_samples"]
    assert plan["evaluations"] > 0 and plan["effort"] == plan["evaluations"] and plan["episodes"] is None
    assert plan["wall_s"] > 0
    path = ",".join(map(str, plan["path"]))
    assert re.fullmatch(rf"greedy on area_one <0, 26, 25 m>: f_D = {plan['mi']:.6f} nats, cost {plan['cost']:.2f} m, "
                        rf"{len(plan['path'])} vertices, \d+\.\d s\npath: {path}\nwrote {re.escape(str(out))}\n", text), text
    rc, text, err = run(capsys, *common, "--kernel", "fitted", "--json")
    assert rc == 0, err
    assert json.loads(text)["kernel"] == {"preset": "fitted", **world_kernel(area_one, "fitted").to_json()}
    no_default = tmp_path / "w"
    spec = small_spec()
    del spec["kernel"]
    write_world(no_default, spec)
    rc, text, err = run(capsys, "plan", "--world", str(no_default), "--start", "0", "--end", "3", "--budget", "6",
                        "--planner", "greedy", "--quiet", "--json")
    assert rc == 0, err
    assert json.loads(text)["kernel"]["preset"] == "fitted"


def test_plan_records_each_planners_own_extras(capsys, tmp_path):
    """rl-naive records its exploration and, training in episodes as rl does, writes its learning
    curve beside its plan; ga records the walks it scored (its effort), brute whether it was
    complete and the complete walks it enumerated (its effort)."""
    common = ["plan", "--world", "area_one", "--start", "0", "--end", "0", "--budget", "15", "--quiet", "--json"]
    out = tmp_path / "p.json"
    rc, text, err = run(capsys, *common, "--planner", "rl-naive", "--episodes", "100", "--out", str(out))
    assert rc == 0, err
    assert json.loads(out.read_text())["exploration"] == "naive"
    assert (tmp_path / "p.curve.csv").read_text().startswith("epoch,episodes,avg_reward")
    rc, text, err = run(capsys, *common, "--planner", "ga", "--generations", "3", "--population", "10")
    assert rc == 0, err
    plan = json.loads(text)
    assert plan["walks_scored"] == plan["effort"] > 0
    rc, text, err = run(capsys, *common, "--planner", "brute")
    assert rc == 0, err
    plan = json.loads(text)
    assert plan["complete"] is True and plan["walks"] == plan["effort"] > 0


def test_the_learning_curve_has_a_row_per_epoch_of_50_episodes(capsys, tmp_path):
    """An RL plan of 250 episodes (150 trained, the default share of 0.4 climbing): 3 epochs of 50,
    the CSV's episodes column counting them; best_mi never falls."""
    import csv

    out = tmp_path / "p.json"
    assert run(capsys, "plan", "--world", "area_one", "--start", "0", "--end", "0", "--budget", "10", "--quiet",
               "--episodes", "250", "--out", str(out))[0] == 0
    with open(tmp_path / "p.curve.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [int(r["epoch"]) for r in rows] == [1, 2, 3] and [int(r["episodes"]) for r in rows] == [50, 100, 150]
    best = [float(r["best_mi"]) for r in rows]
    assert best == sorted(best) and best[-1] <= json.loads(out.read_text())["mi"] + 1e-9


def test_curves_plots_every_run_labelled_by_its_plan(capsys, tmp_path, monkeypatch):
    """`curves` of a run folder: each *.curve.csv in name order, every row as numbers, labelled
    "planner B=budget" from the plan beside it, or by its name without one."""
    import robot_ipp.plots as plots

    got = []
    monkeypatch.setattr(plots, "plot_curves", lambda runs, out: got.extend(runs) or Path(out))
    folder = tmp_path / "runs"
    folder.mkdir()
    header = "epoch,episodes,avg_reward,valid_frac,best_mi,epsilon,wall_s\n"
    (folder / "b.curve.csv").write_text(header + "1,50,0.5,1.0,20.5,0.3,1.2\n2,100,0.75,1.0,21.25,0.2,2.5\n")
    (folder / "a.curve.csv").write_text(header + "1,50,1.5,0.5,10,0.9,0.5\n")
    (folder / "b.json").write_text(json.dumps({"planner": "rl", "budget": 22.5}))
    out = tmp_path / "c.png"
    assert run(capsys, "curves", str(folder), "--out", str(out)) == (0, f"wrote {out}\n", "")
    keys = header.strip().split(",")
    assert got == [("a", [dict(zip(keys, [1.0, 50.0, 1.5, 0.5, 10.0, 0.9, 0.5]))]),
                   ("rl B=22.5", [dict(zip(keys, [1.0, 50.0, 0.5, 1.0, 20.5, 0.3, 1.2])),
                                  dict(zip(keys, [2.0, 100.0, 0.75, 1.0, 21.25, 0.2, 2.5]))])]
