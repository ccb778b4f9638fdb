"""What a command writes never replaces what it must not (a device, a link, an input, another
kind of file), and what the system refuses (a full disk, a name too long, a folder gone) is one
line and exit 2, with the older files intact."""

from __future__ import annotations

import json
import os
import signal
import stat
import subprocess
import threading
from pathlib import Path

import pytest

from robot_ipp.cli import main

PLAN = ["plan", "--world", "area_one", "--start", "0", "--end", "0", "--budget", "10", "--planner", "greedy", "--quiet"]


def run(capsys, *argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def one_line(rc, err, message):
    assert rc == 2 and err.count("\n") == 1 and err.startswith("robot-ipp: error: ") and message in err, err


def fifo_reader(folder: Path):
    """A FIFO in ``folder`` and a thread reading it whole: (its path, the list its text lands in,
    the thread)."""
    fifo = folder / "fifo"
    os.mkfifo(fifo)
    got: list[str] = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_text()), daemon=True)
    reader.start()
    return fifo, got, reader


def signalled_under_way(argv, marker: str, send, wait_s: float = 20.0) -> tuple[int, str]:
    """robot-ipp ``argv`` run as a terminal's foreground job; ``send(proc)`` once ``marker`` shows
    on its stderr (its progress bar: imports are slow on a busy machine). Its exit status and
    stderr."""
    import sys
    import time

    from tests.conftest import start_foreground_job

    proc = start_foreground_job([sys.executable, "-m", "robot_ipp.cli", *map(str, argv)], stderr=subprocess.PIPE,
                                text=True)
    seen: list[str] = []
    stderr = proc.stderr
    assert stderr is not None  # stderr=PIPE
    reader = threading.Thread(target=lambda: seen.extend(iter(lambda: stderr.read(1), "")), daemon=True)
    reader.start()
    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None and marker not in "".join(seen):
        time.sleep(0.1)
    assert proc.poll() is None, "".join(seen)
    send(proc)
    try:
        status = proc.wait(timeout=wait_s)
    finally:
        proc.kill()
    reader.join(timeout=10)
    return status, "".join(seen)


def test_a_plan_into_a_pipe_leaves_the_pipe(capsys, tmp_path):
    fifo, got, reader = fifo_reader(tmp_path)
    rc, _, err = run(capsys, *PLAN, "--out", fifo)
    reader.join(timeout=30)
    assert rc == 0, err
    assert stat.S_ISFIFO(os.stat(fifo).st_mode) and json.loads(got[0])["planner"] == "greedy"


def test_a_plan_through_a_link_replaces_the_file_it_names(capsys, tmp_path):
    real = tmp_path / "real.json"
    real.write_text(json.dumps({"an": "older plan"}))
    link = tmp_path / "link.json"
    link.symlink_to(real)
    assert run(capsys, *PLAN, "--out", link)[0] == 0
    assert link.is_symlink() and json.loads(real.read_text())["planner"] == "greedy"


def test_a_recording_is_never_made_into_a_pipe(capsys, tmp_path):
    assert run(capsys, *PLAN, "--out", tmp_path / "p.json")[0] == 0
    fifo = tmp_path / "fifo.mcap"
    os.mkfifo(fifo)
    rc, _, err = run(capsys, "simulate", "--plan", tmp_path / "p.json", "--out", fifo, "--quiet")
    one_line(rc, err, f"cannot record to {fifo}: it is a device or a pipe")
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)


def test_csv_tables_are_a_kind_no_other_output_replaces(capsys, tmp_path):
    curve = tmp_path / "a.curve.csv"
    text = "epoch,episodes,avg_reward,valid_frac,best_mi,epsilon,wall_s\n1,50,0.5,1.0,20.5,0.3,1.2\n"
    curve.write_text(text)
    one_line(*run(capsys, "curves", curve, "--out", curve)[::2], "it is a CSV table, and this writes a PNG figure")
    one_line(*run(capsys, "world", "render", "area_one", "--out", curve)[::2], "it is a CSV table")
    one_line(*run(capsys, *PLAN, "--out", curve)[::2], "it is a CSV table, and this writes a JSON file")
    assert curve.read_text() == text


def test_world_build_never_writes_over_its_own_floor_plan(capsys, tmp_path, two_rooms_png):
    folder = tmp_path / "fp"
    folder.mkdir()
    source = folder / "floorplan.png"
    source.write_bytes(two_rooms_png.read_bytes())
    rc, _, err = run(capsys, "world", "build", "--floorplan", source, "--scale", "0.05", "--out", folder)
    one_line(rc, err, "is the input itself (--floorplan)")
    assert source.read_bytes() == two_rooms_png.read_bytes() and sorted(folder.iterdir()) == [source]


@pytest.mark.parametrize("inner", ["mission.mcap", "validation.json", "validation.png", "plan.json"])
def test_run_checks_the_files_of_its_folder_before_planning(capsys, tmp_path, inner):
    folder = tmp_path / "r"
    (folder / inner).mkdir(parents=True)
    rc, _, err = run(capsys, "run", "--world", "area_one", "--start", 0, "--end", 0, "--budget", 5, "--planner", "greedy",
                     "--out-dir", tmp_path, "--name", "r", "--quiet")
    one_line(rc, err, f"cannot write {folder / inner}: it is a folder")
    assert sorted(p.name for p in folder.iterdir()) == [inner]  # nothing planned, nothing recorded


@pytest.mark.parametrize("name, message", [
    ("p" * 300 + ".json", "is 305 bytes long; the most here is"),
    ("p" * 240 + ".json", "the file system takes 255, less room for a temporary name"),
])
def test_a_name_too_long_is_one_line_before_any_work(capsys, tmp_path, name, message):
    one_line(*run(capsys, *PLAN, "--out", tmp_path / name)[::2], message)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("out, message", [("", "an output path is empty"), ("TMP/newdir/", "a path ending in / is a folder")])
def test_an_empty_output_or_one_ending_in_a_slash_is_refused(capsys, tmp_path, out, message):
    one_line(*run(capsys, *PLAN, "--out", out.replace("TMP", str(tmp_path)))[::2], message)
    assert list(tmp_path.iterdir()) == []


def test_a_full_disk_is_one_line_and_keeps_the_older_plan(capsys, tmp_path, monkeypatch):
    import robot_ipp.files

    out = tmp_path / "p.json"
    out.write_text('{"an": "older plan"}')

    def full(src, dst):
        raise OSError(28, "No space left on device", str(dst))

    monkeypatch.setattr(robot_ipp.files.os, "replace", full)
    rc, _, err = run(capsys, *PLAN, "--out", out)
    one_line(rc, err, f"{out}: No space left on device")
    assert out.read_text() == '{"an": "older plan"}' and [p.name for p in tmp_path.iterdir()] == ["p.json"]


def test_a_deleted_working_folder_is_one_line(capsys, tmp_path, monkeypatch):
    gone = tmp_path / "gone"
    gone.mkdir()
    monkeypatch.chdir(gone)
    gone.rmdir()
    one_line(*run(capsys, *PLAN, "--out", "p.json")[::2], "the current folder no longer exists")


def test_json_nested_too_deeply_is_one_line(capsys, tmp_path):
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100000 + "]" * 100000)
    one_line(*run(capsys, "simulate", "--plan", deep, "--out", tmp_path / "x.mcap")[::2], "nests too deeply")


def test_a_pipe_given_as_a_plan_is_called_what_it_is(capsys, tmp_path):
    fifo = tmp_path / "plan.json"
    os.mkfifo(fifo)
    one_line(*run(capsys, "simulate", "--plan", fifo, "--out", tmp_path / "x.mcap")[::2],
             f"plan file {fifo} is not a regular file (a pipe or a device?)")


def test_a_checkpoint_of_the_format_missing_keys_is_one_line(capsys, tmp_path):
    import torch

    from robot_ipp.planners.rl import CHECKPOINT_FORMAT

    ck = tmp_path / "ck.pt"
    torch.save({"format": CHECKPOINT_FORMAT, "world": {}}, ck)
    one_line(*run(capsys, "plan", "--world", "area_one", "--start", "0", "--end", "0", "--budget", "10", "--quiet",
                  "--resume", ck)[::2], f"checkpoint {ck} lacks problem, network, options")


def test_bench_seeds_are_bounded(capsys, tmp_path):
    one_line(*run(capsys, "bench", "paper", "--quick", "--worlds", "area_one", "--planners", "ga", "--seeds", 10**9,
                  "--out", tmp_path / "b", "--quiet")[::2], "--seeds must be from 1 to 100")


def test_a_bench_never_writes_into_another_benchs_folder(tmp_path):
    from robot_ipp.bench.paper import sweep_clock
    from robot_ipp.errors import UserError

    (tmp_path / "sweep.json").write_text(json.dumps({"bench": "paper", "wall_s": 5.0, "invocations": 1}))
    with pytest.raises(UserError, match="holds the results of `robot-ipp bench paper`; give bench policy its own"):
        with sweep_clock(tmp_path, 1, "process", "policy"):
            pass
    (tmp_path / "sweep.json").write_text(json.dumps({"profile": {}, "wall_s": 5.0, "invocations": 1}))  # before "bench"
    with pytest.raises(UserError, match="bench paper"):
        with sweep_clock(tmp_path, 1, "process", "transfer"):
            pass
    for summary, bench in (({"policies": [], "configs": []}, "policy"), ({"lines": []}, "transfer")):
        legacy = tmp_path / bench
        legacy.mkdir()
        (legacy / "sweep.json").write_text(json.dumps({"wall_s": 5.0, "invocations": 1}))
        (legacy / "summary.json").write_text(json.dumps(summary))
        with pytest.raises(UserError, match=f"holds the results of `robot-ipp bench {bench}`"):
            with sweep_clock(legacy, 1, "process", "paper"):
                pass
    with sweep_clock(tmp_path, 1, "process", "paper"):
        pass
    meta = json.loads((tmp_path / "sweep.json").read_text())
    assert meta["bench"] == "paper" and meta["invocations"] == 2 and meta["wall_s"] >= 5.0


def test_ctrl_c_stops_a_planner_that_never_asks_at_once():
    """ga, brute, rg and greedy do not ask whether to stop: the first Ctrl-C aborts them (exit
    130) instead of promising a safe point they never reach. RL and policy ask."""
    from robot_ipp.cli import _StopFlag
    from robot_ipp.planners import REGISTRY, stops_when_asked

    assert {p for p in REGISTRY if stops_when_asked(p)} == {"rl", "rl-naive", "policy"}
    with _StopFlag(graceful=False) as stop, pytest.raises(KeyboardInterrupt):
        signal.raise_signal(signal.SIGINT)
    assert not stop()
    with _StopFlag(graceful=True) as stop:
        signal.raise_signal(signal.SIGINT)
        assert stop()
        with pytest.raises(KeyboardInterrupt):
            signal.raise_signal(signal.SIGINT)


def test_the_recording_of_a_link_replaces_the_file_it_names(capsys, tmp_path):
    assert run(capsys, *PLAN, "--out", tmp_path / "p.json")[0] == 0
    real = tmp_path / "real.mcap"
    real.write_bytes(b"\x89MCAP0\r\n older")
    link = tmp_path / "link.mcap"
    link.symlink_to(real)
    rc, _, err = run(capsys, "simulate", "--plan", tmp_path / "p.json", "--out", link, "--quiet")
    assert rc == 0, err
    assert link.is_symlink() and real.read_bytes().startswith(b"\x89MCAP") and real.stat().st_size > 1000
    assert sorted(p.name for p in Path(tmp_path).iterdir()) == ["link.mcap", "p.json", "real.mcap"]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_long_ga_plan_stops_at_once_on_ctrl_c_or_sigterm(tmp_path, sig):
    """ga never asks whether to stop, so the first signal ends it (it used to promise a safe point
    and run on); SIGTERM runs the same cleanup as Ctrl-C and ends the same way."""
    out = tmp_path / "p.json"
    status, err = signalled_under_way([*PLAN[:-3], "--planner", "ga", "--generations", "1000000", "--out", out], "walk",
                                      lambda proc: os.killpg(proc.pid, sig))
    assert status == 130 and err.rstrip().splitlines()[-1] == "robot-ipp: interrupted" and "Traceback" not in err, err
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_a_plan_into_a_stream_writes_no_learning_curve_beside_it(capsys, tmp_path):
    """(A pipe of the test's own, not /dev/null: a regression must not touch the machine's devices.)"""
    fifo, got, reader = fifo_reader(tmp_path)
    rc, _, err = run(capsys, "plan", "--world", "area_one", "--start", "0", "--end", "0", "--budget", "10",
                     "--episodes", "20", "--quiet", "--out", fifo)
    reader.join(timeout=30)
    assert rc == 0, err
    assert json.loads(got[0])["planner"] == "rl" and [p.name for p in tmp_path.iterdir()] == ["fifo"]


def test_a_link_into_a_missing_folder_is_refused_before_the_work(capsys, tmp_path):
    link = tmp_path / "p.json"
    link.symlink_to(tmp_path / "no" / "such" / "p.json")
    (tmp_path / "no").write_text("a file where the folder would be")
    one_line(*run(capsys, *PLAN, "--out", link)[::2], f"cannot write {link}: {tmp_path / 'no'} is a file, not a folder")


def test_a_world_folder_name_leaves_room_for_its_staging_folder(capsys, tmp_path, two_rooms_png):
    before = sorted(tmp_path.iterdir())
    out = tmp_path / ("w" * 240)
    one_line(*run(capsys, "world", "build", "--floorplan", two_rooms_png, "--scale", "0.05", "--out", out)[::2],
             "less room for a temporary name")
    assert sorted(tmp_path.iterdir()) == before


def test_a_link_into_a_folder_not_made_yet_is_written_there(capsys, tmp_path):
    link = tmp_path / "p.json"
    link.symlink_to(tmp_path / "later" / "p.json")
    assert run(capsys, *PLAN, "--out", link)[0] == 0
    assert link.is_symlink() and json.loads((tmp_path / "later" / "p.json").read_text())["planner"] == "greedy"


def test_a_read_only_descriptor_is_refused_before_the_work(capsys, tmp_path):
    src = tmp_path / "in.txt"
    src.write_text("input")
    fd = os.open(src, os.O_RDONLY)
    try:
        one_line(*run(capsys, *PLAN, "--out", f"/proc/self/fd/{fd}")[::2], f"descriptor {fd} is not open for writing")
    finally:
        os.close(fd)
    assert src.read_text() == "input"


def test_sigterm_during_an_rl_plan_keeps_its_checkpoint(tmp_path):
    """SIGTERM acts as Ctrl-C for RL too: it stops at the next round, writes the checkpoint, exit 130."""
    from robot_ipp.planners.rl import load_checkpoint

    ck, out = tmp_path / "ck.pt", tmp_path / "p.json"
    status, err = signalled_under_way(["plan", "--world", "area_one", "--start", "0", "--end", "0", "--budget", "20",
                                       "--episodes", "100000", "--checkpoint", ck, "--out", out], " ep",
                                      lambda proc: proc.send_signal(signal.SIGTERM), wait_s=60.0)
    assert status == 130 and "interrupted after" in err and f"--resume {ck}" in err and "Traceback" not in err, err
    assert 0 < load_checkpoint(ck)["counters"]["episodes"] < 100000 and not out.exists()


def test_a_file_at_the_learning_curves_name_that_is_no_curve_is_kept(capsys, tmp_path):
    """A plan with no curve removes an older curve beside its --out, but only a learning curve:
    a user's file of that name is refused before the work, not deleted."""
    notes = tmp_path / "res.curve.csv"
    notes.write_text("Name,Score\nada,3\n")
    one_line(*run(capsys, *PLAN, "--out", tmp_path / "res.json")[::2], f"{notes} is there and is not a learning curve")
    assert notes.read_text() == "Name,Score\nada,3\n" and not (tmp_path / "res.json").exists()
    curve = "epoch,episodes,avg_reward,valid_frac,best_mi,epsilon,wall_s\r\n1,50,0.5,1.0,20.5,0.3,1.2\r\n"
    notes.write_text(curve)
    assert run(capsys, *PLAN, "--out", tmp_path / "res.json")[0] == 0 and not notes.exists()  # an older plan's curve


@pytest.mark.parametrize("closed", [">&-", "2>&-"])
def test_a_closed_stdout_or_stderr_is_no_traceback(tmp_path, closed):
    import sys

    plan = tmp_path / "p.json"
    cli = f"{sys.executable} -m robot_ipp.cli"
    base = f"{cli} plan --world area_one --start 0 --end 0 --budget 10 --planner greedy --out {plan}"
    res = subprocess.run(["bash", "-c", f"{base} {closed} && {cli} simulate --plan {plan} --out {tmp_path / 's.mcap'} "
                                        f"{closed}"], capture_output=True, text=True, cwd=str(Path(__file__).parents[1]))
    assert res.returncode == 0 and "Traceback" not in res.stderr + res.stdout, res.stderr
    assert json.loads(plan.read_text())["planner"] == "greedy" and (tmp_path / "s.mcap").stat().st_size > 1000


def test_world_build_through_a_dangling_link_builds_where_it_points(capsys, tmp_path, two_rooms_png):
    link = tmp_path / "lw"
    link.symlink_to(tmp_path / "newworld")
    rc, _, err = run(capsys, "world", "build", "--floorplan", two_rooms_png, "--scale", "0.05", "--spacing", "1.0",
                     "--out", link)
    assert rc == 0, err
    assert link.is_symlink() and (tmp_path / "newworld" / "world.json").is_file()
    assert json.loads((tmp_path / "newworld" / "world.json").read_text())["name"] == "lw"


def test_a_recording_replaced_keeps_its_mode(capsys, tmp_path):
    assert run(capsys, *PLAN, "--out", tmp_path / "p.json")[0] == 0
    rec = tmp_path / "s.mcap"
    assert run(capsys, "simulate", "--plan", tmp_path / "p.json", "--out", rec, "--quiet")[0] == 0
    rec.chmod(0o600)
    assert run(capsys, "simulate", "--plan", tmp_path / "p.json", "--out", rec, "--quiet")[0] == 0
    assert stat.S_IMODE(rec.stat().st_mode) == 0o600


@pytest.mark.skipif(os.geteuid() != 0, reason="makes a private character device (mknod needs root)")
def test_policy_train_into_a_device_writes_no_evaluation_files_beside_it(capsys, tmp_path):
    dev = tmp_path / "mynull"
    os.mknod(dev, stat.S_IFCHR | 0o666, os.makedev(1, 3))
    rc, _, err = run(capsys, "policy", "train", "--world", "area_one", "--budgets", "8", "12", "--episodes", "50",
                     "--quiet", "--out", dev)
    assert rc == 0, err
    assert stat.S_ISCHR(os.stat(dev).st_mode) and [p.name for p in tmp_path.iterdir()] == ["mynull"]


def test_a_recording_through_a_link_into_a_folder_not_made_yet_is_written_there(capsys, tmp_path):
    assert run(capsys, *PLAN, "--out", tmp_path / "p.json")[0] == 0
    link = tmp_path / "r.mcap"
    link.symlink_to(tmp_path / "later" / "r.mcap")
    rc, _, err = run(capsys, "simulate", "--plan", tmp_path / "p.json", "--out", link, "--quiet")
    assert rc == 0, err
    assert link.is_symlink() and (tmp_path / "later" / "r.mcap").read_bytes().startswith(b"\x89MCAP")


def test_a_descriptor_open_for_reading_and_writing_is_written(capsys, tmp_path):
    """`--out /proc/self/fd/N` of a descriptor opened O_RDWR (a shell's `N<>file`) is open for
    writing: the plan goes there, not a refusal."""
    target = tmp_path / "rw.json"
    target.write_text("")
    fd = os.open(target, os.O_RDWR)
    try:
        rc, _, err = run(capsys, *PLAN, "--out", f"/proc/self/fd/{fd}")
    finally:
        os.close(fd)
    assert rc == 0, err
    assert json.loads(target.read_text())["planner"] == "greedy" and [p.name for p in tmp_path.iterdir()] == ["rw.json"]


def test_a_descriptor_not_open_is_refused_before_the_work(capsys, tmp_path, monkeypatch):
    """`--out /dev/fd/N` of a descriptor this process has not open (a shell's `N>&-`): one line
    naming it, before any planning (it used to fail only when the plan was written)."""
    import robot_ipp.planners

    fd = os.open(os.devnull, os.O_WRONLY)
    os.close(fd)  # a descriptor number that is not open now
    with pytest.raises(OSError):
        os.fstat(fd)

    def no_planning(*a, **k):
        raise AssertionError("planned before refusing the output")

    monkeypatch.setattr(robot_ipp.planners, "run_planner", no_planning)
    rc, out, err = run(capsys, *PLAN, "--out", f"/proc/self/fd/{fd}")
    assert (rc, out) == (2, "")
    assert err == f"robot-ipp: error: cannot write /proc/self/fd/{fd}: this process's descriptor {fd} is not open for writing\n"


def test_a_stream_this_process_may_not_write_is_no_shortcut(tmp_path, monkeypatch):
    """A device or pipe is taken at once only where it may be written (os.access): one that may
    not is checked as a file would be, here in a folder that takes no new files. (As root every
    file may be written, so both checks are made to fail.)"""
    import tempfile

    from robot_ipp.cli import _writable
    from robot_ipp.errors import UserError

    fifo = tmp_path / "ro.fifo"
    os.mkfifo(fifo, 0o444)

    def refuse(*a, **k):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(os, "access", lambda path, mode, **k: False)
    monkeypatch.setattr(tempfile, "TemporaryDirectory", refuse)
    with pytest.raises(UserError, match=f"cannot write {fifo}: cannot create files in {tmp_path}"):
        _writable(fifo)
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)


def test_a_name_of_exactly_the_most_bytes_is_writable(tmp_path):
    """The bound is inclusive: a file name that leaves just the room for its temporary name is
    writable, one byte more is refused naming the most; a folder on the way needs no such room."""
    from robot_ipp.cli import _writable
    from robot_ipp.errors import UserError
    from robot_ipp.files import TMP_EXTRA

    most = os.pathconf(tmp_path, "PC_NAME_MAX")
    room = most - TMP_EXTRA
    fits = tmp_path / ("p" * (room - 5) + ".json")
    assert _writable(fits, kind="a JSON file") == fits
    with pytest.raises(UserError, match=f"is {room + 1} bytes long; the most here is {room} \\(the file system takes "
                                        f"{most}, less room for a temporary name\\); choose a shorter one$"):
        _writable(tmp_path / ("q" * (room - 4) + ".json"))
    deep = tmp_path / ("d" * (room + 10)) / "p.json"  # a folder's name longer than a file's room, within the system's
    assert _writable(deep) == deep
    assert list(tmp_path.iterdir()) == []  # the checks leave nothing behind


def test_a_dangling_link_at_the_learning_curves_name_is_kept(capsys, tmp_path):
    """A link at NAME.curve.csv that names no file is no learning curve: refused before the work,
    the link left as it was (a plan without a curve would remove it)."""
    link = tmp_path / "res.curve.csv"
    link.symlink_to(tmp_path / "elsewhere.csv")
    one_line(*run(capsys, *PLAN, "--out", tmp_path / "res.json")[::2], f"{link} is there and is not a learning curve")
    assert link.is_symlink() and sorted(p.name for p in tmp_path.iterdir()) == ["res.curve.csv"]


def test_a_sigterm_ignored_by_whoever_started_us_stays_ignored():
    """`nohup`-like starters ignore SIGTERM: sigterm_as_interrupt leaves that as it is (and puts
    a handler of its own only where SIGTERM would end the process)."""
    from robot_ipp.errors import sigterm_as_interrupt

    old = signal.signal(signal.SIGTERM, signal.SIG_IGN)
    try:
        with sigterm_as_interrupt():
            assert signal.getsignal(signal.SIGTERM) is signal.SIG_IGN
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        with sigterm_as_interrupt(), pytest.raises(KeyboardInterrupt):
            assert signal.getsignal(signal.SIGTERM) not in (signal.SIG_DFL, signal.SIG_IGN)  # (else it would end pytest)
            signal.raise_signal(signal.SIGTERM)
        assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL
    finally:
        signal.signal(signal.SIGTERM, old)


def test_a_files_kind_is_told_by_its_first_bytes_and_header(tmp_path):
    """A JSON file that begins with blank lines is still a JSON file (a figure is not written over
    it); a text file of single words on a line is no CSV table (a plan may replace it)."""
    from robot_ipp.cli import _writable
    from robot_ipp.errors import UserError

    plan = tmp_path / "p.json"
    plan.write_text('\n  {"planner": "greedy"}\n')
    with pytest.raises(UserError, match="it is a JSON file, and this writes a PNG figure"):
        _writable(plan, kind="a PNG figure")
    notes = tmp_path / "notes"
    notes.write_text("todo\nbuy milk\n")
    assert _writable(notes, kind="a JSON file") == notes
    assert plan.read_text() == '\n  {"planner": "greedy"}\n' and notes.read_text() == "todo\nbuy milk\n"


def test_a_folder_name_too_long_on_the_way_to_a_file_is_named(capsys, tmp_path):
    """`--out DIR/NAME/p.json` with a NAME over the file system's limit: the line names that
    name and the most, not a world.json the user never gave (the world-file check looks for one
    in every folder above the output, and a name that long is no folder with a world in it)."""
    most = os.pathconf(tmp_path, "PC_NAME_MAX")
    out = tmp_path / ("e" * (most + 1)) / "p.json"
    one_line(*run(capsys, *PLAN, "--out", out)[::2],
             f"cannot write {out}: the name {'e' * 24}... is {most + 1} bytes long; the most here is {most}; "
             "choose a shorter one")
    assert list(tmp_path.iterdir()) == []


def test_a_quoted_value_is_cut_only_beyond_its_width():
    """errors.shown quotes a user's value in a message: a repr of exactly the width is shown
    whole, one character more is cut to the width with '...'."""
    from robot_ipp.errors import shown

    exact = "x" * 38  # repr adds the two quotes: 40 characters
    assert shown(exact) == repr(exact) and len(shown(exact)) == 40
    assert shown(exact + "y") == repr(exact + "y")[:37] + "..." and len(shown(exact + "y")) == 40
    assert shown(12345, width=5) == "12345" and shown(123456, width=5) == "12..."


def test_a_plan_name_with_no_room_for_a_learning_curve_is_refused_only_where_one_is_written(capsys, tmp_path):
    """NAME.curve.csv is 5 bytes longer than NAME.json: with NAME.json 2 bytes short of the most,
    an RL plan (which writes the curve) is refused naming the curve, a greedy plan (which writes
    none) is written."""
    from robot_ipp.files import TMP_EXTRA

    room = os.pathconf(tmp_path, "PC_NAME_MAX") - TMP_EXTRA
    out = tmp_path / ("p" * (room - 2 - len(".json")) + ".json")
    rc, _, err = run(capsys, *PLAN[:-3], "--planner", "rl", "--episodes", "2", "--quiet", "--out", out)
    one_line(rc, err, f"is {room + 3} bytes long; the most here is {room}")
    assert "curve.csv" in err and list(tmp_path.iterdir()) == []
    rc, _, err = run(capsys, *PLAN, "--out", out)
    assert rc == 0, err
    assert json.loads(out.read_text())["planner"] == "greedy" and list(tmp_path.iterdir()) == [out]
