"""End to end, headless: plan -> simulate -> MCAP -> validate; kill and recover; bad input."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from robot_ipp.cli import main
from robot_ipp.field import RSSField
from robot_ipp.log import TOPICS, read_run

PLAN_20 = {"planner": "brute", "world": "area_one", "start": 0, "end": 0, "budget": 20.0,
           "path": [0, 1, 3, 4, 7, 6, 5, 2, 0], "mi": 17.758486314028964, "cost": 20.0, "kernel": {"preset": "paper"}}
D = 0.5  # area_one's sample interval [m]
SAMPLE_POS_TOL = 0.03  # [m] samples lie within this of the plan's sample positions


def run(capsys, *argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.fixture(scope="module")
def mission(tmp_path_factory):
    """One 20 m tour driven and validated (shared by the tests below)."""
    d = tmp_path_factory.mktemp("mission")
    plan = d / "plan.json"
    plan.write_text(json.dumps(PLAN_20))
    rec = d / "tour.mcap"
    assert main(["simulate", "--plan", str(plan), "--out", str(rec), "--seed", "3", "--quiet"]) == 0
    return d, plan, rec


def test_recording_has_every_topic_and_reads_back(mission):
    _, _, rec = mission
    assert rec.is_file() and not Path(str(rec) + ".part").exists()
    run_ = read_run(rec)
    assert set(TOPICS) <= set(run_.topics)
    assert run_.status["status"] == "completed"
    assert {"world.json", "robot.urdf", "plan.json"} <= set(run_.attachments)
    assert {"mission", "result"} <= set(run_.metadata)
    assert json.loads(run_.metadata["mission"]["seed"]) == 3
    assert run_.topics["/wifi/rss"] == len(run_.samples_xy) == run_.status["n_samples"] == 41
    assert run_.topics["/tf"] == run_.topics["/robot/pose"] > 20 * 60  # 20 Hz over > 60 s


def test_samples_are_d_apart_and_readings_match_the_field(mission, area_one):
    _, _, rec = mission
    r = read_run(rec)
    gaps = np.diff(r.samples_distance)
    assert np.allclose(gaps[:-1], D, atol=1e-9) and 0 < gaps[-1] <= D + 1e-9  # last: the arrival sample
    # along the trajectory: the driven path between consecutive samples is about d long
    assert np.all(np.linalg.norm(np.diff(r.samples_xy, axis=0), axis=1) <= D + 1e-6)
    assert np.all(np.diff(r.samples_t) > 0)
    resid = r.samples_rss - RSSField(area_one).value(r.samples_xy)
    assert np.abs(resid).max() < 5.0  # 5 sigma of the 1 dB reading noise
    assert resid.std() == pytest.approx(1.0, rel=0.1)


def test_validate_json_shows_the_information_is_real(mission, capsys):
    d, _, rec = mission
    png = d / "v.png"
    rc, out, err = run(capsys, "validate", rec, "--json", "--png", png)
    assert rc == 0, err
    v = json.loads(out)
    for key in ("status", "n_samples", "distance_m", "planned_mi", "realized_mi", "entropy_before", "entropy_after",
                "rmse_before", "rmse_after", "comparisons"):
        assert key in v
    assert v["status"] == "completed" and v["n_samples"] == 41
    assert v["realized_mi"] == pytest.approx(v["planned_mi"], rel=0.03)  # stated tolerance: 3 %
    assert v["entropy_after"] < v["entropy_before"]
    assert v["rmse_after"] < v["rmse_before"]
    assert set(v["comparisons"]) == {"shortest", "random"}
    for c in v["comparisons"].values():
        assert c["realized_mi"] < v["realized_mi"] and c["cost"] <= 20.0 + 1e-9
    assert v["comparisons"]["shortest"]["path"] == [0]
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_validate_without_a_free_grid_cell_writes_null_not_nan(mission, capsys, monkeypatch):
    """A floor plan too small for one free 0.5 m cell: the grid's errors are null in the JSON
    (json.loads of NaN is no standard JSON) and "none" in the summary, with no warning line."""
    from robot_ipp import validate

    monkeypatch.setattr(validate, "free_grid", lambda world, *a, **k: np.zeros((0, 2)))
    rc, out, err = run(capsys, "validate", mission[2], "--json", "--png", mission[0] / "v0.png")
    assert rc == 0 and err == ""
    v = json.loads(out, parse_constant=lambda c: pytest.fail(f"{c} in the JSON"))
    assert v["grid_rmse_before"] is None and v["grid_rmse_after"] is None and v["grid_mae_after"] is None
    assert v["rmse_after"] < v["rmse_before"]
    assert "on the free-space grid none (no free grid cell of 0.5 m)" in "\n".join(validate.summary_lines(v))


def test_inspect_text_csv_and_render(mission, capsys):
    d, _, rec = mission
    rc, out, err = run(capsys, "inspect", rec, "--csv", d / "s.csv", "--render", d / "r.png")
    assert rc == 0, err
    assert "completed" in out and "/wifi/rss" in out and "41 samples" in out
    rows = (d / "s.csv").read_text().splitlines()
    assert len(rows) == 42 and rows[0].startswith("index,t_s,x_m,y_m,distance_m,rss_ap0_dbm")
    # each row is its /wifi/rss record, decoded here with the mcap reader, to the CSV's decimals
    recs = [json.loads(data) for *_, data in _messages(rec)["/wifi/rss"]]
    for i, (line, r) in enumerate(zip(rows[1:], recs, strict=True)):
        cells = [float(c) for c in line.split(",")]
        assert cells[0] == i and len(cells) == 5 + len(r["rss"])
        assert cells[1:5] == pytest.approx([r["t"], r["x"], r["y"], r["distance"]], abs=1e-4)
        assert cells[5:] == pytest.approx(r["rss"], abs=1e-3)
    assert (d / "r.png").read_bytes()[:4] == b"\x89PNG"
    rc, out, _ = run(capsys, "inspect", rec, "--json")
    info = json.loads(out)
    assert info["n_samples"] == 41 and info["topics"]["/wifi/rss"] == 41


def _doctor(path: Path) -> subprocess.CompletedProcess:
    exe = shutil.which("pymcap-cli") or str(Path(sys.executable).with_name("pymcap-cli"))
    return subprocess.run([exe, "doctor", str(path)], capture_output=True, text=True, timeout=120)


def test_recording_passes_mcap_doctor(mission):
    res = _doctor(mission[2])
    assert res.returncode == 0, res.stdout + res.stderr
    assert "passed" in res.stdout


def _simulate_proc(plan: Path, out: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "robot_ipp.cli", "simulate", "--plan", str(plan), "--out", str(out),
                             "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for_chunks(part: Path, proc, nbytes: int = 60_000, timeout: float = 60.0):
    t0 = time.time()
    while time.time() - t0 < timeout:
        if part.exists() and part.stat().st_size > nbytes:
            return
        if proc.poll() is not None:
            pytest.fail(f"simulate ended before the test could interrupt it: {proc.stderr.read()}")
        time.sleep(0.05)
    pytest.fail("the recording did not grow")


def test_sigkill_then_recover(tmp_path, capsys):
    plan = tmp_path / "plan.json"
    plan.write_text(json.dumps(PLAN_20))
    out = tmp_path / "killed.mcap"
    part = Path(str(out) + ".part")
    proc = _simulate_proc(plan, out)
    _wait_for_chunks(part, proc)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    assert not out.exists() and part.exists()
    with open(part, "rb") as fh:  # killed: no footer, no closing magic
        fh.seek(-8, os.SEEK_END)
        assert fh.read(8) != b"\x89MCAP0\r\n"
    fixed = tmp_path / "fixed.mcap"
    rc, text, err = run(capsys, "recover", part, "-o", fixed)
    assert rc == 0, err
    assert "cut at the last complete chunk" in text
    r = read_run(fixed)
    assert r.topics["/tf"] > 0 and len(r.samples_xy) > 0 and "/map/scene" in r.topics
    assert {"world.json", "robot.urdf", "plan.json"} <= set(r.attachments) and "mission" in r.metadata
    assert _doctor(fixed).returncode == 0


def test_sigterm_finishes_the_file(tmp_path):
    plan = tmp_path / "plan.json"
    plan.write_text(json.dumps(PLAN_20))
    out = tmp_path / "term.mcap"
    proc = _simulate_proc(plan, out)
    _wait_for_chunks(Path(str(out) + ".part"), proc)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=60) == 130
    r = read_run(out)
    assert r.status["status"] == "interrupted" and r.topics["/wifi/rss"] > 0


BAD_PLANS = {  # a hand-edited plan: every one is refused before the simulator starts
    "float_ids": {**PLAN_20, "path": [0, 1, 3.5, 1, 0]},
    "bool_ids": {**PLAN_20, "path": [False, True, False]},
    "kernel_text": {**PLAN_20, "kernel": "paper"},
    "world_list": {**PLAN_20, "world": ["area_one"]},
    "mi_text": {**PLAN_20, "mi": "abc"},
    "budget_null": {**PLAN_20, "budget": None},
    "over_budget": {**PLAN_20, "budget": 2.0},
}


@pytest.mark.parametrize("case", ["missing", "corrupt", "other_world", "not_a_plan", "folder", *BAD_PLANS])
def test_bad_plan_is_one_line_exit_2(tmp_path, capsys, case):
    plan = tmp_path / "plan.json"
    if case == "corrupt":
        plan.write_text(json.dumps(PLAN_20)[:40])
    elif case == "other_world":  # a walk of area_two (61 vertices) labelled area_one
        plan.write_text(json.dumps({**PLAN_20, "path": [0, 1, 60, 1, 0]}))
    elif case == "not_a_plan":
        plan.write_text(json.dumps({"hello": 1}))
    elif case == "folder":
        plan.mkdir()
    elif case in BAD_PLANS:
        plan.write_text(json.dumps(BAD_PLANS[case]))
    rc, out, err = run(capsys, "simulate", "--plan", plan, "--out", tmp_path / "x.mcap")
    assert rc == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and err.startswith("robot-ipp: error:")
    assert not (tmp_path / "x.mcap").exists() and not (tmp_path / "x.mcap.part").exists()


@pytest.mark.parametrize("cmd", ["inspect", "validate"])
def test_unreadable_mcap_is_one_line_exit_2(tmp_path, capsys, cmd):
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"\x89MCAP0\r\n" + os.urandom(500))
    for target in (bad, tmp_path / "missing.mcap"):
        rc, out, err = run(capsys, cmd, target)
        assert rc == 2 and len(err.strip().splitlines()) == 1 and err.startswith("robot-ipp: error:"), err


def test_recover_refuses_garbage(tmp_path, capsys):
    bad = tmp_path / "bad.mcap.part"
    bad.write_bytes(os.urandom(300))
    rc, _, err = run(capsys, "recover", bad, "-o", tmp_path / "o.mcap")
    assert rc == 2 and "nothing to salvage" in err and not (tmp_path / "o.mcap").exists()


def test_recover_refuses_a_recording_cut_before_its_first_message(mission, tmp_path, capsys):
    """The header, schemas and channels of a real recording but none of its messages: recover
    used to write a file that inspect then refused; it is one line now and writes nothing."""
    import struct

    data = mission[2].read_bytes()
    pos = 8  # past the magic; records are opcode (u8), length (u64 LE), body: cut inside the first chunk (0x06)
    while data[pos] != 0x06:
        pos += 9 + struct.unpack("<Q", data[pos + 1 : pos + 9])[0]
    assert pos > 100  # the header, metadata and attachments come before it, and survive
    cut = tmp_path / "early.mcap.part"
    cut.write_bytes(data[: pos + 100])
    rc, _, err = run(capsys, "recover", cut, "-o", tmp_path / "o.mcap")
    assert rc == 2 and "nothing to salvage" in err and "no message before the damage" in err
    assert not (tmp_path / "o.mcap").exists() and not (tmp_path / "o.mcap.tmp").exists()


def test_runs_of_other_seeds_get_their_own_folders(tmp_path, capsys):
    """The default run folder names the seed when it is not 0, so a rerun with another --seed does
    not replace the first run (seed 0 keeps the name the README shows)."""
    for seed in ("0", "7"):
        rc, _, err = run(capsys, "run", "--world", "area_one", "--start", 0, "--end", 0, "--budget", 5, "--planner",
                         "greedy", "--seed", seed, "--out-dir", tmp_path, "--quiet")
        assert rc == 0, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["area_one_0_0_B5_greedy", "area_one_0_0_B5_greedy_s7"]
    for folder in tmp_path.iterdir():
        assert json.loads((folder / "plan.json").read_text())["seed"] == (7 if folder.name.endswith("_s7") else 0)


def test_run_loads_and_checks_its_world_once(tmp_path, capsys, monkeypatch):
    """`run` hands the world it loaded and checked (the field at every vertex and pilot too) to its
    plan and simulation steps rather than loading it again in each; only its validation step reads
    the world again, as `validate` does, from the plan attached to the recording."""
    import robot_ipp.planners
    import robot_ipp.world

    loads = []
    real = robot_ipp.world.load_world

    def counted(*a, **k):
        loads.append(a)
        return real(*a, **k)

    monkeypatch.setattr(robot_ipp.world, "load_world", counted)
    monkeypatch.setattr(robot_ipp.planners, "load_world", counted)
    rc, _, err = run(capsys, "run", "--world", "area_one", "--start", 0, "--end", 0, "--budget", 5, "--planner",
                     "greedy", "--out-dir", tmp_path, "--quiet")
    assert rc == 0, err
    assert loads == [("area_one",), (str(robot_ipp.world.WORLDS_DIR / "area_one"),)]


def test_run_plans_simulates_and_validates(tmp_path, capsys):
    rc, out, err = run(capsys, "run", "--world", "area_one", "--start", 0, "--end", 26, "--budget", 22, "--planner",
                       "brute", "--out-dir", tmp_path, "--name", "r", "--json", "--quiet")
    assert rc == 0, err
    v = json.loads(out)
    folder = tmp_path / "r"
    assert v["recording"] == str(folder / "mission.mcap") and (folder / "mission.mcap").is_file()
    assert json.loads((folder / "validation.json").read_text()) == v
    plan = json.loads((folder / "plan.json").read_text())
    assert plan["path"][0] == 0 and plan["path"][-1] == 26 and plan["cost"] <= 22 + 1e-9
    assert v["status"] == "completed" and v["realized_mi"] == pytest.approx(v["planned_mi"], rel=0.03)
    assert (folder / "validation.png").is_file()


def test_truncated_recording_is_one_line_exit_2_and_recoverable(mission, tmp_path, capsys):
    data = mission[2].read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    rc, _, err = run(capsys, "inspect", cut)
    assert rc == 2 and len(err.strip().splitlines()) == 1
    assert f"if it was cut short, salvage it with: robot-ipp recover {cut} -o FIXED.mcap" in err
    rc, _, err = run(capsys, "recover", cut, "-o", tmp_path / "new" / "fixed.mcap")  # a folder not made yet
    assert rc == 0, err
    r = read_run(tmp_path / "new" / "fixed.mcap")
    assert 0 < len(r.samples_xy) < 41  # the first half of the run, up to its last complete chunk


@pytest.mark.parametrize("argv", [["inspect", "REC", "--csv", "REC"], ["inspect", "REC", "--render", "REC"],
                                  ["validate", "REC", "--png", "REC"], ["simulate", "--plan", "PLAN", "--out", "PLAN"]])
def test_an_output_over_its_own_input_is_refused(mission, capsys, argv):
    """--csv/--render/--png naming the recording, or --out naming the plan: one line, and the
    input is left as it was (it used to be written over)."""
    d, plan, rec = mission
    before = {rec: rec.read_bytes(), plan: plan.read_bytes()}
    rc, _, err = run(capsys, *[{"REC": rec, "PLAN": plan}.get(a, a) for a in argv])
    assert rc == 2 and err.count("\n") == 1 and "is the input itself" in err
    assert {rec: rec.read_bytes(), plan: plan.read_bytes()} == before


def test_two_outputs_of_inspect_naming_one_file_are_refused(mission, tmp_path, capsys):
    rc, _, err = run(capsys, "inspect", mission[2], "--csv", tmp_path / "x", "--render", tmp_path / "x")
    assert rc == 2 and err == f"robot-ipp: error: --csv and --render name the same file {tmp_path / 'x'}; give each its own path\n"
    assert not (tmp_path / "x").exists()


def test_simulate_keeps_a_killed_runs_part(mission, tmp_path, capsys):
    """A .part beside --out is a killed run's recording: refused, not written over."""
    out = tmp_path / "again.mcap"
    part = tmp_path / "again.mcap.part"
    part.write_bytes(b"a killed run's chunks")
    rc, _, err = run(capsys, "simulate", "--plan", mission[1], "--out", out, "--quiet")
    assert rc == 2 and err.count("\n") == 1 and "robot-ipp recover" in err
    assert part.read_bytes() == b"a killed run's chunks" and not out.exists()


@pytest.mark.parametrize("fault", ["bug", "disk_full", "second_ctrl_c"])
def test_a_mission_that_breaks_off_keeps_the_older_recording(mission, tmp_path, capsys, monkeypatch, fault):
    """The mission stops with an exception after writing some messages: the older recording at
    --out is kept; what was written is finished (readable) in NAME.mcap.part. A full disk is one
    line and exit 2, a second Ctrl-C exit 130, a bug its traceback."""
    import robot_ipp.sim.mission as mission_mod

    out = tmp_path / "kept.mcap"
    shutil.copy(mission[2], out)
    older = out.read_bytes()
    real = mission_mod.run_mission

    def breaks(world, wp, field, kernel, rng, params, sink, stop, **kw):
        sink.start(world, wp, kw["path"])
        sink.log(0.5, "info", "driving")
        raise {"bug": RuntimeError("a bug"), "disk_full": OSError(28, "No space left on device"),
               "second_ctrl_c": KeyboardInterrupt()}[fault]

    monkeypatch.setattr(mission_mod, "run_mission", breaks)
    if fault == "bug":
        with pytest.raises(RuntimeError, match="a bug"):
            main(["simulate", "--plan", str(mission[1]), "--out", str(out), "--quiet"])
    else:
        try:
            rc = main(["simulate", "--plan", str(mission[1]), "--out", str(out), "--quiet"])
        except SystemExit as e:  # the CLI's exit 130, as for a stopped plan
            rc = e.code
        err = capsys.readouterr().err
        assert rc == (2 if fault == "disk_full" else 130) and err.count("\n") == 1 and "kept.mcap.part" in err
    monkeypatch.setattr(mission_mod, "run_mission", real)
    assert out.read_bytes() == older
    part = read_run(tmp_path / "kept.mcap.part")
    assert part.topics == {"/map/scene": 1, "/log": 1} and "plan.json" in part.attachments


def test_a_recording_without_samples_or_status_inspects_and_validates_in_one_line(tmp_path, capsys):
    """No /wifi/rss and no /mission/status (a run killed at once, then recovered): inspect says
    0 samples; validate says there is nothing to validate, one line."""
    from robot_ipp.log import McapRecorder

    plan = tmp_path / "plan.json"
    plan.write_text(json.dumps(PLAN_20))
    world_json = (Path(__file__).resolve().parent.parent / "worlds" / "area_one" / "world.json").read_bytes()
    rec = McapRecorder(tmp_path / "empty.mcap", {}, {"plan.json": ("application/json", plan.read_bytes()),
                                                     "world.json": ("application/json", world_json)})
    rec.log(0.0, "info", "started")
    rec.close()
    rc, out, err = run(capsys, "inspect", tmp_path / "empty.mcap", "--json")
    assert rc == 0, err
    assert json.loads(out)["n_samples"] == 0
    rc, _, err = run(capsys, "validate", tmp_path / "empty.mcap")
    assert rc == 2 and err.count("\n") == 1 and "holds no WiFi samples" in err


def test_validate_reports_an_unknown_distance_as_null():
    from robot_ipp.validate import _number_or_none

    assert [_number_or_none(v) for v in (None, float("nan"), "x", 3, 2.5)] == [None, None, None, 3.0, 2.5]


def test_run_into_a_used_folder_drops_the_older_validation(tmp_path, capsys, monkeypatch):
    """A new run in a folder of an earlier one: once the new plan is written, the earlier
    validation.json/png (of the other plan) are removed, so an interrupted run leaves no mismatch."""
    import robot_ipp.cli as cli

    folder = tmp_path / "r"
    folder.mkdir()
    for name in ("validation.json", "validation.png", "plan.json"):
        (folder / name).write_text("the earlier run's")

    def interrupted(*a, **k):
        raise SystemExit(130)

    monkeypatch.setattr(cli, "simulate_plan", interrupted)
    with pytest.raises(SystemExit):
        main(["run", "--world", "area_one", "--start", "0", "--end", "0", "--budget", "12", "--planner", "greedy",
              "--out-dir", str(tmp_path), "--name", "r", "--quiet"])
    assert sorted(p.name for p in folder.iterdir()) == ["plan.json"]
    assert json.loads((folder / "plan.json").read_text())["budget"] == 12


@pytest.mark.parametrize("argv, message", [
    (["--start", "99"], "start vertex 99 is not in world area_one"),
    (["--planner", "foo"], "unknown planner 'foo'"),
    (["--world", "nowhere"], "unknown world 'nowhere'"),
    (["--name", "../elsewhere"], "--name must be a folder name inside --out-dir"),
    (["--name", ".."], "--name must be a folder name inside --out-dir, not a path; got '..'"),  # --out-dir's parent
    (["--name", ""], "--name must be a folder name inside --out-dir, not a path; got ''"),  # not the default name
])
def test_run_bad_input_is_one_line_before_any_progress_line(tmp_path, capsys, argv, message):
    base = {"--world": "area_one", "--start": "0", "--end": "0", "--budget": "12", "--planner": "greedy"}
    base.update(dict(zip(argv[::2], argv[1::2])))
    rc, _, err = run(capsys, "run", *[x for kv in base.items() for x in kv], "--out-dir", tmp_path)
    assert rc == 2 and err.count("\n") == 1 and message in err, err
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize("cmd", ["validate", "inspect"])
def test_a_damaged_attachment_is_one_line(mission, tmp_path, capsys, cmd):
    """One flipped byte inside the attached robot.urdf: the mcap reader does not check attachment
    CRCs, so read_run does (it had been read and validated as if whole)."""
    data = bytearray(mission[2].read_bytes())
    at = data.index(b"<robot") + 10
    data[at] ^= 0x01
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    rc, _, err = run(capsys, cmd, bad)
    assert rc == 2 and err.count("\n") == 1
    assert f"{bad}: its attachment 'robot.urdf' is damaged (its bytes do not match their CRC)" in err


# ------------------------------------------------------------------------------ read_run and recover, on files written here


def _recording(path: Path, rss_of=lambda i: [-40.0 - i, -60.0 + i]) -> dict:
    """A short recording written by McapRecorder without a simulation: a log line at 0.25 s,
    states at 0.5, 1, 1.5 s, samples at 0.6, 1.1, 1.6 s (readings ``rss_of(index)``), the status
    at 3 s. Returns what was written."""
    from robot_ipp.log import McapRecorder
    from robot_ipp.sim.records import MissionResult, Sample

    rec = McapRecorder(path, {"mission": {"seed": 3, "note": "x"}}, {"plan.json": ("application/json", b'{"a": 1}')})
    rec.log(0.25, "INFO", "started")
    poses = [(0.5 * k, (1.0 + k, 2.0 - k, 0.1)) for k in (1, 2, 3)]
    for t, pos in poses:
        rec.state(t, pos, (0.0, 0.0, 0.0, 1.0), 0.0, (0.3, 0.1), (1.0, 2.0), 0.25 * t)
    samples = [Sample(i, 0.1 + 0.5 * (i + 1), np.array([3.0 + i, 4.0 - i]), 0.5 * i, np.array(rss_of(i), dtype=float))
               for i in range(3)]
    for s in samples:
        rec.sample(s)
    rec.finish(3.0, MissionResult("completed", "", 3.0, 1.0, 1.1, samples, 2, 2, 0.5, 100))
    return {"poses": poses, "samples": samples}


def test_read_run_decodes_what_the_recorder_wrote(tmp_path):
    """read_run of a recording whose every message is known: its time span runs from the first
    message (the log line, 0.25 s) to the last (the status, 3 s), the samples, poses, counts per
    topic, metadata, attachments and status are those written."""
    wrote = _recording(tmp_path / "r.mcap")
    r = read_run(tmp_path / "r.mcap")
    assert (r.start_ns, r.end_ns, r.duration_s) == (250_000_000, 3_000_000_000, 2.75)
    assert r.topics == {"/log": 1, "/tf": 3, "/robot/pose": 3, "/cmd_vel": 3, "/wifi/rss": 3, "/wifi/samples": 3,
                        "/mission/status": 1}
    s = wrote["samples"]
    assert r.samples_t.tolist() == [x.t for x in s] and r.samples_distance.tolist() == [x.distance for x in s]
    assert r.samples_xy.tolist() == [x.xy.tolist() for x in s] and r.samples_rss.tolist() == [x.rss.tolist() for x in s]
    assert r.pose_t.tolist() == [t for t, _ in wrote["poses"]]
    assert r.pose_xy.tolist() == [list(p[:2]) for _, p in wrote["poses"]]
    assert r.status["status"] == "completed" and r.status["n_samples"] == 3
    assert json.loads(r.metadata["mission"]["seed"]) == 3 and r.attachments == {"plan.json": b'{"a": 1}'}


@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
def test_read_run_refuses_a_reading_that_is_not_a_finite_number(tmp_path, bad):
    """A /wifi/rss record with a NaN or infinite reading (JSON lets the recorder write both) is one
    UserError line, not a sample for validate's GP."""
    from robot_ipp.errors import UserError

    _recording(tmp_path / "r.mcap", rss_of=lambda i: [-40.0, bad if i == 1 else -50.0])
    with pytest.raises(UserError, match="its /wifi/rss samples are malformed .*not a finite number"):
        read_run(tmp_path / "r.mcap")


def test_read_run_refuses_a_recording_of_no_messages(tmp_path):
    """A valid MCAP file with metadata and an attachment but no message is no recording to read."""
    from robot_ipp.errors import UserError
    from robot_ipp.log import McapRecorder

    rec = McapRecorder(tmp_path / "none.mcap", {"mission": {"seed": 1}}, {"plan.json": ("application/json", b"{}")})
    rec.close()
    with pytest.raises(UserError, match="holds no messages"):
        read_run(tmp_path / "none.mcap")


def test_recover_of_a_finished_file_copies_every_record_as_it_was(tmp_path):
    """recover of a complete MCAP file (written here with the mcap writer, every field distinct:
    publish time apart from log time, sequences, attachment times, a channel of no schema) says
    it was complete, counts what it copied, and the copy holds the same messages, attachments and
    metadata, field by field."""
    from mcap.reader import make_reader
    from mcap.writer import Writer

    from robot_ipp.log import recover

    src = tmp_path / "in.mcap"
    with open(src, "wb") as fh:
        w = Writer(fh)
        w.start(profile="", library="test")
        s1 = w.register_schema("A", "jsonschema", b'{"type": "object"}')
        s2 = w.register_schema("B", "jsonschema", b"{}")
        chans = [w.register_channel("/a", "json", s1, {"k": "v"}), w.register_channel("/b", "json", s2),
                 w.register_channel("/raw", "bytes", 0)]
        for k in range(30):
            w.add_message(chans[k % 3], log_time=1000 + 7 * k, data=json.dumps({"k": k}).encode(),
                          publish_time=500 + 3 * k, sequence=100 + k)
        w.add_attachment(11, 22, "one.json", "application/json", b'{"x": 1}')
        w.add_attachment(33, 44, "two.bin", "application/octet-stream", bytes(range(256)))
        w.add_metadata("m1", {"a": "1"})
        w.add_metadata("m2", {"b": "2", "c": "3"})
        w.finish()
    counts = recover(src, tmp_path / "out.mcap")
    assert counts == {"messages": 30, "attachments": 2, "metadata": 2, "channels": 3, "complete": True}

    def records(path):
        with open(path, "rb") as fh:
            r = make_reader(fh)
            msgs = [(ch.topic, ch.message_encoding, ch.metadata, sc.name if sc else None, m.log_time, m.publish_time,
                     m.sequence, m.data) for sc, ch, m in r.iter_messages()]
            atts = [(a.name, a.media_type, a.create_time, a.log_time, a.data) for a in r.iter_attachments()]
            meta = [(m.name, m.metadata) for m in r.iter_metadata()]
        return msgs, atts, meta

    assert records(tmp_path / "out.mcap") == records(src)
    assert records(src)[0][0][5] == 500 and records(src)[1][0][2:4] == (11, 22)  # the fields are distinct


def test_recover_refuses_to_write_over_its_input(tmp_path):
    """recover -o naming its own input (as given, or through a link) is one line, and the input
    keeps its bytes: salvaging must never replace the only copy of a killed run."""
    from robot_ipp.errors import UserError
    from robot_ipp.log import recover

    part = tmp_path / "r.mcap"
    _recording(part)
    before = part.read_bytes()
    (tmp_path / "link.mcap").symlink_to(part)
    for out in (part, tmp_path / "link.mcap"):
        with pytest.raises(UserError, match="give -o a different path"):
            recover(part, out)
    assert part.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["link.mcap", "r.mcap"]


def _messages(path: Path) -> dict[str, list]:
    """topic -> [(schema name, message encoding, log time, publish time, sequence, data)] of an MCAP file."""
    from mcap.reader import make_reader

    out: dict[str, list] = {}
    with open(path, "rb") as fh:
        for sc, ch, m in make_reader(fh).iter_messages(log_time_order=False):
            out.setdefault(ch.topic, []).append((sc.name if sc else None, ch.message_encoding, m.log_time, m.publish_time, m.sequence,
                                                 m.data))
    return out


def test_the_recorder_writes_each_message_field_by_field(tmp_path, area_one):
    """McapRecorder's file decoded with the mcap reader and foxglove's protobuf classes: /tf and
    /robot/pose carry the pose given (frame map -> base_link, the quaternion x, y, z, w as given, the
    timestamp to the nanosecond); each /wifi/samples entity is sample-<index>, a sphere at the
    sample 5 cm up, coloured by its best reading (-30 dBm red, -62.5 halfway, below -95 blue);
    /log keeps the level (an unknown one as INFO); /map/scene is scene_update's; /mission/status
    and the result metadata hold the outcome; metadata strings stay as they are, other values are
    JSON; log time = publish time = simulation time, sequences count per topic."""
    from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
    from foxglove_schemas_protobuf.Log_pb2 import Log
    from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
    from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
    from mcap.reader import make_reader

    from robot_ipp.log import McapRecorder, scene_update
    from robot_ipp.sim.records import MissionResult, Sample

    out = tmp_path / "r.mcap"
    waypoints = np.array([[0.0, 0.0], [1.0, 2.0], [3.0, 2.5]])
    rec = McapRecorder(out, {"mission": {"seed": 3, "note": "x", "cfg": {"a": [1, 2]}}},
                       {"plan.json": ("application/json", b'{"a": 1}'), "robot.urdf": ("application/xml", b"<robot/>")})
    rec.start(area_one, waypoints, [0, 1, 2])
    rec.log(0.25, "WARN", "careful")
    rec.log(0.3, "NOPE", "unknown level")
    states = [(1.5, (1.0, 2.0, 0.1), (0.1, 0.2, 0.3, 0.9)), (2.25, (1.5, 2.5, 0.1), (0.0, 0.0, 0.6, 0.8))]
    for t, pos, quat in states:
        rec.state(t, pos, quat, 0.0, (0.3, 0.1), (1.0, 2.0), 0.5 * t)
    samples = [Sample(0, 1.6, np.array([3.0, 4.0]), 0.5, np.array([-30.0, -95.0])),
               Sample(1, 2.1, np.array([3.5, 4.5]), 1.0, np.array([-95.0, -62.5])),
               Sample(2, 2.7, np.array([4.0, 5.0]), 1.5, np.array([-120.0, -100.0]))]
    for s in samples:
        rec.sample(s)
    rec.finish(3.0, MissionResult("completed", "done", 3.0, 1.0, 1.1, samples, 2, 3, 0.5, 100))
    msgs = _messages(out)
    ns = 1_000_000_000
    for topic, rows in msgs.items():
        assert [r[4] for r in rows] == list(range(len(rows))), topic
        assert all(r[2] == r[3] for r in rows), topic
    # /tf and /robot/pose
    assert [r[:3] for r in msgs["/tf"]] == [("foxglove.FrameTransform", "protobuf", int(t * ns)) for t, _, _ in states]
    for (t, pos, quat), r, p in zip(states, msgs["/tf"], msgs["/robot/pose"]):
        tf = FrameTransform.FromString(r[5])
        assert (tf.timestamp.seconds, tf.timestamp.nanos) == (int(t), round((t % 1) * ns))
        assert (tf.parent_frame_id, tf.child_frame_id) == ("map", "base_link")
        assert (tf.translation.x, tf.translation.y, tf.translation.z) == pos
        assert (tf.rotation.x, tf.rotation.y, tf.rotation.z, tf.rotation.w) == quat
        pose = PoseInFrame.FromString(p[5])
        assert pose.frame_id == "map" and pose.timestamp == tf.timestamp
        assert (pose.pose.position, pose.pose.orientation) == (tf.translation, tf.rotation)
    # /wifi/samples
    colours = [(1.0, 0.2, 0.0), (0.5, 0.8, 0.5), (0.0, 0.2, 1.0)]
    assert [r[2] for r in msgs["/wifi/samples"]] == [int(round(s.t * ns)) for s in samples]
    for s, r, colour in zip(samples, msgs["/wifi/samples"], colours):
        [ent] = SceneUpdate.FromString(r[5]).entities
        assert (ent.id, ent.frame_id, ent.timestamp.seconds, ent.timestamp.nanos) == (
            f"sample-{s.index}", "map", int(s.t), int(round((s.t % 1) * ns)))
        [sphere] = ent.spheres
        assert (sphere.pose.position.x, sphere.pose.position.y, sphere.pose.position.z) == (s.xy[0], s.xy[1], 0.05)
        assert (sphere.size.x, sphere.size.y, sphere.size.z) == (0.2, 0.2, 0.2)
        assert (sphere.color.r, sphere.color.g, sphere.color.b, sphere.color.a) == pytest.approx((*colour, 1.0))
    # /log
    logs = [Log.FromString(r[5]) for r in msgs["/log"]]
    assert [(lg.level, lg.message, lg.name, lg.timestamp.nanos) for lg in logs] == [
        (Log.WARNING, "careful", "robot_ipp", 250_000_000), (Log.INFO, "unknown level", "robot_ipp", 300_000_000)]
    # /map/scene, at t = 0
    [(name, enc, t0, _, _, data)] = msgs["/map/scene"]
    assert (name, enc, t0) == ("foxglove.SceneUpdate", "protobuf", 0)
    assert SceneUpdate.FromString(data) == scene_update(area_one, waypoints)
    # /cmd_vel and /mission/status (JSON)
    assert [(r[0], r[1], json.loads(r[5])) for r in msgs["/cmd_vel"]] == [
        ("robot_ipp.CmdVel", "json", {"t": t, "v": 0.3, "omega": 0.1, "wheel_left": 1.0, "wheel_right": 2.0,
                                      "distance": 0.5 * t}) for t, _, _ in states]
    status = {"status": "completed", "reason": "done", "duration_s": 3.0, "distance_m": 1.0, "odometry_m": 1.1,
              "n_samples": 3, "waypoints_reached": 2, "n_waypoints": 3}
    [(name, enc, t_end, _, _, data)] = msgs["/mission/status"]
    assert (name, enc, t_end, json.loads(data)) == ("robot_ipp.MissionStatus", "json", 3 * ns, status)
    # metadata (mission first, result last) and attachments, as written
    with open(out, "rb") as fh:
        r = make_reader(fh)
        meta = [(m.name, m.metadata) for m in r.iter_metadata()]
        atts = [(a.name, a.media_type, a.data) for a in r.iter_attachments()]
    result = {k: json.dumps(v) for k, v in {**status, "wall_s": 0.5, "real_time_factor": 6.0, "physics_steps": 100}.items()}
    assert meta == [("mission", {"seed": "3", "note": "x", "cfg": '{"a": [1, 2]}'}), ("result", result)]
    assert atts == [("plan.json", "application/json", b'{"a": 1}'), ("robot.urdf", "application/xml", b"<robot/>")]


def test_scene_update_draws_the_walls_plan_waypoints_and_access_points_of_the_world(area_one):
    """/map/scene's four entities against the world: one cube per wall box (centred on it, its size,
    1 m high, dark for heavy walls and grey for light ones), the plan as one line strip through every
    waypoint, a sphere on each waypoint, and each access point as an orange sphere 1 m up labelled
    AP<i> (from AP0) above it; all in map, frame-locked."""
    from robot_ipp.floorplan import HEAVY
    from robot_ipp.log import scene_update

    waypoints = np.array([[0.0, 0.0], [1.0, 2.0], [3.0, 2.5], [0.5, 0.25]])
    ents = {e.id: e for e in scene_update(area_one, waypoints).entities}
    assert list(ents) == ["walls", "plan", "waypoints", "access_points"]
    assert all(e.frame_id == "map" and e.frame_locked for e in ents.values())
    boxes, kinds = area_one.floorplan.wall_boxes()
    cubes = ents["walls"].cubes
    assert len(cubes) == len(boxes) and {int(k) for k in kinds} == {1, 2}
    for c, b, k in zip(cubes, boxes, kinds):
        assert (c.pose.position.x, c.pose.position.y, c.pose.position.z) == pytest.approx(
            ((b[0] + b[2]) / 2, (b[1] + b[3]) / 2, 0.5))
        assert (c.size.x, c.size.y, c.size.z) == pytest.approx((b[2] - b[0], b[3] - b[1], 1.0))
        assert (c.color.r, c.color.a) == pytest.approx((0.1, 0.9) if k == HEAVY else (0.5, 0.7))
    [line] = ents["plan"].lines
    assert [(p.x, p.y, p.z) for p in line.points] == [(x, y, 0.02) for x, y in waypoints.tolist()]
    assert [(s.pose.position.x, s.pose.position.y) for s in ents["waypoints"].spheres] == [tuple(w) for w in waypoints.tolist()]
    aps = ents["access_points"]
    assert [(s.pose.position.x, s.pose.position.y, s.pose.position.z) for s in aps.spheres] == [
        (x, y, 1.0) for x, y in area_one.access_points.tolist()]
    assert [(t.text, t.pose.position.x, t.pose.position.y, t.pose.position.z) for t in aps.texts] == [
        (f"AP{i}", x, y, 1.4) for i, (x, y) in enumerate(area_one.access_points.tolist())]
    assert aps.texts[0].text == "AP0" and len(aps.texts) == len(area_one.access_points) == 10


@pytest.mark.parametrize("argv, line", [
    (["--max-speed", "0"], "--max-speed must be a positive finite number, got 0.0"),
    (["--max-speed", "inf"], "--max-speed must be a positive finite number, got inf"),
    (["--timeout", "0"], "--timeout must be a positive finite number, got 0.0"),
    (["--timeout", "inf"], "--timeout must be a positive finite number, got inf"),
    (["--out", "OUT.rec"], "the recording must be a .mcap file, got OUT.rec"),
])
def test_simulate_bad_options_are_one_line_and_record_nothing(mission, tmp_path, capsys, argv, line):
    """A robot speed or timeout of 0 or infinity (the bounds are open), or a recording not named
    .mcap: the whole line, exit 2, no recording or .part left."""
    out = str(tmp_path / "x.mcap")
    argv = [str(tmp_path / a) if a.startswith("OUT") else a for a in argv]
    rc, text, err = run(capsys, "simulate", "--plan", mission[1], "--out", out, "--quiet", *argv)
    assert (rc, text) == (2, "") and err == f"robot-ipp: error: {line.replace('OUT', str(tmp_path / 'OUT'))}\n"
    assert list(tmp_path.iterdir()) == []


def test_a_mission_that_fails_exits_1_and_keeps_its_recording(mission, tmp_path, capsys):
    """A mission that does not complete (here: out of time after 2 simulated seconds) is no bad
    input and no success: exit 1, its line says why, and the recording is finished."""
    out = tmp_path / "short.mcap"
    with pytest.raises(SystemExit) as end:
        main(["simulate", "--plan", str(mission[1]), "--out", str(out), "--timeout", "2", "--quiet"])
    text, err = capsys.readouterr()
    assert end.value.code == 1 and err == "" and text.count("\n") == 1
    assert text.startswith("mission failed: timeout after 2 s") and text.endswith(f"; wrote {out}\n")
    assert read_run(out).status["status"] == "failed" and sorted(p.name for p in tmp_path.iterdir()) == ["short.mcap"]


@pytest.mark.parametrize("flag, name, data, there, writes", [
    ("--csv", "fig.png", b"\x89PNG\r\n\x1a\n" + bytes(100), "a PNG figure", "a CSV table"),
    ("--csv", "ck.pt", b"PK\x03\x04" + bytes(100), "a checkpoint", "a CSV table"),
    ("--render", "samples.csv", b"index,t_s,x_m\n0,0.5,1.0\n", "a CSV table", "a PNG figure"),
    ("--render", "p.json", b'{"planner": "rl"}', "a JSON file", "a PNG figure"),
])
def test_inspect_never_writes_over_another_kind_of_file(mission, tmp_path, capsys, flag, name, data, there, writes):
    """inspect's --csv and --render are outputs of a kind like every other: a figure, checkpoint,
    table or plan already there of another kind is refused before the recording is read, as it was."""
    target = tmp_path / name
    target.write_bytes(data)
    rc, out, err = run(capsys, "inspect", mission[2], flag, target)
    assert (rc, out) == (2, "")
    assert err == f"robot-ipp: error: cannot write {target}: it is {there}, and this writes {writes}; give another path\n"
    assert target.read_bytes() == data and [p.name for p in tmp_path.iterdir()] == [name]


def test_run_refuses_a_killed_runs_part_in_its_folder_before_planning(tmp_path, capsys):
    """`run` into the folder of a run that was killed mid-mission: its mission.mcap.part is
    refused before any planning, kept as it was, and nothing is written beside it."""
    folder = tmp_path / "r"
    folder.mkdir()
    part = folder / "mission.mcap.part"
    part.write_bytes(b"a killed run's chunks")
    rc, out, err = run(capsys, "run", "--world", "area_one", "--start", "0", "--end", "0", "--budget", "12", "--planner",
                       "greedy", "--out-dir", tmp_path, "--name", "r", "--quiet")
    assert (rc, out) == (2, "")
    assert err == (f"robot-ipp: error: {part} holds the unfinished recording of an earlier run; salvage it with "
                   f"`robot-ipp recover {part} -o FIXED.mcap`, or delete it, then run again\n")
    assert part.read_bytes() == b"a killed run's chunks" and [p.name for p in folder.iterdir()] == [part.name]


def test_inspect_text_is_the_recordings_summary(mission, tmp_path, capsys):
    """The text of `inspect`, line by line against read_run: status, duration, the distance of
    /mission/status and the sample count, a line per topic with its count, the metadata and
    attachment names, and a line per file written; --json carries the same values."""
    _, _, rec = mission
    r = read_run(rec)
    csv_out = tmp_path / "s.csv"
    rc, out, err = run(capsys, "inspect", rec, "--csv", csv_out)
    assert rc == 0, err
    assert out.splitlines() == [
        f"{rec}: completed",
        f"duration {r.duration_s:.1f} s, distance {r.status['distance_m']:.2f} m, 41 samples",
        *[f"  {topic:18} {n:7d}" for topic, n in sorted(r.topics.items())],
        f"metadata: {', '.join(sorted(r.metadata))}; attachments: {', '.join(sorted(r.attachments))}",
        f"wrote {csv_out}"]
    assert r.status["distance_m"] == pytest.approx(20.0, abs=0.5)
    rc, out, _ = run(capsys, "inspect", rec, "--json")
    info = json.loads(out)
    assert (info["distance_m"], info["status"], info["reason"]) == (r.status["distance_m"], "completed", "")
    assert info["attachments"] == sorted(r.attachments) and info["metadata"] == sorted(r.metadata)
    assert info["topics"] == r.topics and info["duration_s"] == r.duration_s


def test_inspect_of_a_failed_mission_says_why(mission, tmp_path, capsys):
    """A mission out of time: the first line of `inspect` gives its status and, in brackets, the reason."""
    out = tmp_path / "short.mcap"
    with pytest.raises(SystemExit):
        main(["simulate", "--plan", str(mission[1]), "--out", str(out), "--timeout", "2", "--quiet"])
    capsys.readouterr()
    rc, text, _ = run(capsys, "inspect", out)
    reason = read_run(out).status["reason"]
    assert rc == 0 and reason.startswith("timeout after 2 s")
    assert text.splitlines()[0] == f"{out}: failed ({reason})"


def _random_walk(plan: dict, seed: int) -> list[int]:
    """The random walk validate --seed SEED compares a plan with: the first draw of its stream
    [SEED, 4] (tests/test_recorded_values.py checks the walk and the readings drawn after it)."""
    from robot_ipp.planners import Problem
    from robot_ipp.planners.walks import WalkSpace
    from robot_ipp.reward import RewardModel
    from robot_ipp.world import load_world

    problem = Problem(RewardModel.for_world(load_world(plan["world"]), "paper"), plan["start"], plan["end"], plan["budget"])
    return WalkSpace(problem).problem_walk(np.random.default_rng([seed, 4]))


def test_validate_text_and_its_figure_beside_the_recording(mission, tmp_path, capsys):
    """`validate REC --seed 2` without --png writes REC's stem + .validation.png beside it and says
    so on its last line after the summary of seed 2's validation (its random walk to compare with
    is not seed 0's: the seed reaches the validation)."""
    from robot_ipp.validate import summary_lines, validate_run

    rec = tmp_path / "tour.mcap"
    shutil.copy(mission[2], rec)
    rc, out, err = run(capsys, "validate", rec, "--seed", "2")
    assert rc == 0, err
    png = tmp_path / "tour.validation.png"
    assert png.read_bytes()[:4] == b"\x89PNG"
    report = validate_run(read_run(rec), None, 2)
    assert out == "\n".join(summary_lines(report) + [f"wrote {png}"]) + "\n"
    assert report["comparisons"]["random"]["path"] == _random_walk(PLAN_20, 2) != _random_walk(PLAN_20, 0)


def test_run_folder_holds_the_plan_recording_and_validation_of_its_seed(tmp_path, capsys):
    """`run --seed 7`: the recording's mission seed and the validation's random walk are those of
    seed 7; validation.json names the recording and the plan; the text ends with the files
    written, and the plan step's own line comes on stderr."""
    rc, out, err = run(capsys, "run", "--world", "area_one", "--start", 0, "--end", 0, "--budget", 10, "--planner",
                       "greedy", "--seed", 7, "--out-dir", tmp_path, "--name", "r", "--quiet")
    assert rc == 0, err
    folder = tmp_path / "r"
    rec, plan_path = folder / "mission.mcap", folder / "plan.json"
    assert sorted(p.name for p in folder.iterdir()) == ["mission.mcap", "plan.json", "validation.json", "validation.png"]
    v = json.loads((folder / "validation.json").read_text())
    assert (v["recording"], v["plan"], v["png"]) == (str(rec), str(plan_path), str(folder / "validation.png"))
    r = read_run(rec)
    assert json.loads(r.metadata["mission"]["seed"]) == 7
    assert v["comparisons"]["random"]["path"] == _random_walk(json.loads(plan_path.read_text()), 7)
    lines = out.splitlines()
    assert lines[0] == f"robot-ipp run: {rec}" and lines[-1] == f"wrote {plan_path}, {folder / 'validation.json'}, {v['png']}"
    assert "\ngreedy on area_one <0, 0, 10 m>: f_D = " in err


def test_a_run_whose_mission_fails_exits_1_after_validating_it(tmp_path, capsys):
    """`run` of a mission out of time: the recording is validated all the same, and the run exits 1."""
    with pytest.raises(SystemExit) as end:
        main(["run", "--world", "area_one", "--start", "0", "--end", "0", "--budget", "10", "--planner", "greedy",
              "--timeout", "8", "--out-dir", str(tmp_path), "--name", "r", "--quiet", "--json"])
    out, _ = capsys.readouterr()
    v = json.loads(out)
    assert end.value.code == 1 and v["status"] == "failed" and v["reason"].startswith("timeout after 8 s")
    assert json.loads((tmp_path / "r" / "validation.json").read_text()) == v
