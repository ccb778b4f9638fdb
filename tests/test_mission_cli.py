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


def test_inspect_text_csv_and_render(mission, capsys):
    d, _, rec = mission
    rc, out, err = run(capsys, "inspect", rec, "--csv", d / "s.csv", "--render", d / "r.png")
    assert rc == 0, err
    assert "completed" in out and "/wifi/rss" in out and "41 samples" in out
    rows = (d / "s.csv").read_text().splitlines()
    assert len(rows) == 42 and rows[0].startswith("index,t_s,x_m,y_m,distance_m,rss_ap0_dbm")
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


@pytest.mark.parametrize("case", ["missing", "corrupt", "other_world", "not_a_plan"])
def test_bad_plan_is_one_line_exit_2(tmp_path, capsys, case):
    plan = tmp_path / "plan.json"
    if case == "corrupt":
        plan.write_text(json.dumps(PLAN_20)[:40])
    elif case == "other_world":  # a walk of area_two (61 vertices) labelled area_one
        plan.write_text(json.dumps({**PLAN_20, "path": [0, 1, 60, 1, 0]}))
    elif case == "not_a_plan":
        plan.write_text(json.dumps({"hello": 1}))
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
    rc, _, err = run(capsys, "recover", cut, "-o", tmp_path / "new" / "fixed.mcap")  # a folder not made yet
    assert rc == 0, err
    r = read_run(tmp_path / "new" / "fixed.mcap")
    assert 0 < len(r.samples_xy) < 41  # the first half of the run, up to its last complete chunk
