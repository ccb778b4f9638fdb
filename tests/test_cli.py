import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from robot_ipp.cli import main
from robot_ipp.errors import UserError
from robot_ipp.reward import RewardModel
from tests.conftest import REPO, small_spec, write_world


def run(capsys, *argv):
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def test_world_list(capsys):
    rc, out, _ = run(capsys, "world", "list", "--json")
    assert rc == 0 and {"area_one", "area_two"} <= set(json.loads(out))


@pytest.mark.parametrize("kernel", [None, "paper", "fitted"])
def test_world_show_json_contract(capsys, kernel, area_one):
    argv = ["world", "show", "area_one", "--json"] + (["--kernel", kernel] if kernel else [])
    rc, out, _ = run(capsys, *argv)
    assert rc == 0
    d = json.loads(out)
    assert set(d) == {"name", "vertices", "edges", "sample_interval", "kernel", "pilot", "access_points"}
    assert d["vertices"] == area_one.vertices.tolist()
    assert [e[:2] for e in d["edges"]] == area_one.edges.tolist() and d["edges"][0][2] == 2.5
    assert set(d["kernel"]) == {"name", "variance", "lengthscale", "noise_variance", "jitter"}
    if kernel != "fitted":
        assert d["kernel"]["lengthscale"] == 23.86 and d["kernel"]["name"] == "exponential"


def test_reward_json_matches_library(capsys, area_one):
    rc, out, _ = run(capsys, "reward", "--world", "area_one", "--path", "0,1,3,1,0", "--json")
    assert rc == 0
    d = json.loads(out)
    assert set(d) == {"mi", "cost", "n_samples"}
    assert d["cost"] == 10.0 and d["n_samples"] == 21
    assert d["mi"] == pytest.approx(RewardModel.for_world(area_one, "paper").f([0, 1, 3, 1, 0]), rel=1e-9)
    rc, out2, _ = run(capsys, "reward", "--world", "area_one", "--path", "0,1,3,1,0", "--json", "--kernel", "fitted")
    assert json.loads(out2)["mi"] != d["mi"]


def test_reward_on_a_world_folder(capsys, tmp_path):
    folder = write_world(tmp_path / "w", small_spec())
    rc, out, _ = run(capsys, "reward", "--world", str(folder), "--path", "0,1", "--json")
    assert rc == 0 and json.loads(out)["n_samples"] == 5


def test_render_writes_a_png(capsys, tmp_path):
    for layer in ("entropy", "rss", "none"):
        out = tmp_path / f"{layer}.png"
        rc, text, _ = run(capsys, "world", "render", "area_one", "--out", str(out), "--layer", layer)
        assert rc == 0 and out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        import cv2  # test-only peek at the picture size

        img = cv2.imread(str(out))
        assert img.shape[0] > 400 and img.shape[1] > 400
        assert len(np.unique(img.reshape(-1, 3), axis=0)) > 50  # a colour map, not a blank page


def test_world_build_command(capsys, two_rooms_png, tmp_path):
    out = tmp_path / "mine"
    rc, text, err = run(capsys, "world", "build", "--floorplan", str(two_rooms_png), "--scale", "0.05", "--spacing", "1.0",
                        "--aps", "1,1;9,5", "--n-pilot", "5", "--out", str(out))
    assert rc == 0, err
    rc, text, _ = run(capsys, "world", "show", str(out), "--json")
    d = json.loads(text)
    assert d["access_points"] == [[1.0, 1.0], [9.0, 5.0]] and len(d["pilot"]) == 5
    rc, text, _ = run(capsys, "reward", "--world", str(out), "--path", "0,1", "--json")
    assert rc == 0 and json.loads(text)["mi"] > 0



def test_world_build_replaces_a_world_only_with_force(capsys, two_rooms_png, tmp_path):
    """A world already at --out (a shipped world's copy, say, with its paper kernel) is kept
    unless --force is given."""
    out = write_world(tmp_path / "w", small_spec())
    before = (out / "world.json").read_bytes()
    argv = ["world", "build", "--floorplan", str(two_rooms_png), "--scale", "0.05", "--spacing", "1.0", "--out", str(out)]
    rc, _, err = run(capsys, *argv)
    assert rc == 2 and err == f"robot-ipp: error: --out {out} already holds a world; pass --force to replace it, or choose another folder\n"
    assert (out / "world.json").read_bytes() == before
    assert run(capsys, *argv, "--force")[0] == 0 and (out / "world.json").read_bytes() != before


def test_a_failed_world_build_leaves_the_world_already_there(capsys, two_rooms_png, tmp_path, monkeypatch):
    """The new world is built and checked beside the target: a build that fails at its check
    leaves the world at --out byte for byte, and no half-built folder."""
    import robot_ipp.world as world_mod

    out = tmp_path / "mine"
    argv = ["world", "build", "--floorplan", str(two_rooms_png), "--scale", "0.05", "--spacing", "1.0", "--out", str(out)]
    assert run(capsys, *argv)[0] == 0
    before = {f.name: f.read_bytes() for f in out.iterdir()}

    def refuse(folder):
        raise UserError(f"{folder}: edge 17-18 crosses a wall")

    monkeypatch.setattr(world_mod, "load_world", refuse)
    rc, _, err = run(capsys, *argv[:-2], "--spacing", "0.8", "--out", str(out), "--force")
    assert rc == 2 and err.count("\n") == 1 and "crosses a wall" in err
    assert {f.name: f.read_bytes() for f in out.iterdir()} == before
    assert sorted(f.name for f in tmp_path.iterdir()) == sorted(["mine", two_rooms_png.name])


@pytest.mark.parametrize(
    "argv, message",
    [
        (["reward", "--world", "atlantis", "--path", "0"], "unknown world 'atlantis'"),
        (["reward", "--world", "area_one", "--path", "0,5"], "step 0 -> 5 is not an edge"),
        (["reward", "--world", "area_one", "--path", "0,27"], "vertex 27 is not in world"),
        (["reward", "--world", "area_one", "--path", ""], "path is empty"),
        (["reward", "--world", "area_one", "--path", "0,a"], "comma-separated vertex ids"),
        (["reward", "--world", "area_one", "--path", "0,,1"], "--path has an empty item in '0,,1'; give comma-separated vertex ids such as 0,1,3,1,0"),
        (["reward", "--world", "area_one", "--path", "0,1,"], "--path has an empty item in '0,1,'"),
        (["world", "show", "area_one", "--kernel", "best"], "invalid choice"),
        (["world", "render", "area_one", "--layer", "rss", "--ap", "99"], "--ap must be"),
        (["world", "build", "--floorplan", "/nonexistent.png", "--scale", "0.05", "--out", "/tmp/x"], "does not exist"),
        (["world", "build", "--floorplan", "PLAN", "--scale", "0", "--out", "/tmp/x"], "scale must be a finite number > 0"),
        (["world", "build", "--floorplan", "PLAN", "--scale", "0.05", "--aps", "1,2,3", "--out", "/tmp/x"], "--aps must be"),
        (["world", "build", "--floorplan", "PLAN", "--scale", "inf", "--out", "/tmp/x"], "--scale must be a finite number > 0"),
        (["world", "build", "--floorplan", "PLAN", "--scale", "0.05", "--spacing", "inf", "--out", "/tmp/x"], "--spacing must be"),
        (["world", "build", "--floorplan", "PLAN", "--scale", "0.05", "--spacing", "1e-4", "--out", "/tmp/x"], "raise --spacing"),
        (["world", "build", "--floorplan", "PLAN", "--scale", "0.05", "--clearance", "-1", "--out", "/tmp/x"], "--clearance must be"),
        (["world", "build", "--floorplan", "PLAN", "--scale", "0.05", "--n-aps", "0", "--out", "/tmp/x"], "--n-aps must be >= 1"),
        (["world", "build", "--floorplan", "PLAN", "--scale", "0.05", "--n-pilot", "2", "--out", "/tmp/x"], "at least 3 pilot"),
        (["world", "build", "--floorplan", "PLAN", "--scale", "0.05", "--origin=nan,0", "--out", "/tmp/x"], "finite numbers"),
        (["world", "render", "area_one", "--layer", "rss", "--ap=-1"], "--ap must be"),
        (["world", "build", "--floorplan", "PLAN", "--scale", "0.05", "--sample-interval", "0.001", "--out", "/tmp/x"],
         "--sample-interval 0.001 m is 2e+03 samples along an edge of the --spacing grid (2 m); the most is 1000"),
        (["world", "build", "--floorplan", "PLAN", "--scale", "0.05", "--sample-interval", "1e-320", "--out", "/tmp/x"],
         "m is more than 1000 samples along an edge of the --spacing grid (2 m); the most is 1000"),
        (["world", "build", "--floorplan", "PLAN", "--scale", "0.05", "--diagonal", "--sample-interval", "0.002",
          "--out", "/tmp/x"], "along a diagonal edge of the --spacing grid (2.83 m)"),
        (["world", "build", "--floorplan", "PLAN", "--scale", "0.05", "--sample-interval", "1e9", "--out", "/tmp/x"],
         "--sample-interval 1e+09 m is longer than the floor plan's diagonal (11.7 m): a walk would be sampled at its "
         "start and hardly anywhere else; give at most 11.7 m"),
        (["world", "build", "--floorplan", "PLAN", "--scale", "0.05", "--sample-interval", "inf", "--out", "/tmp/x"],
         "--sample-interval must be a finite number > 0 m, got inf"),
        (["world", "build", "--floorplan", "PLAN", "--scale", "0.05", "--spacing", "nan", "--out", "/tmp/x"],
         "--spacing must be a finite number > 0 m, got nan"),
        (["world", "build", "--floorplan", "PLAN", "--scale", "0.05", "--aps", "2000,1;1,1", "--out", "/tmp/x"],
         "--aps point 0 at [2000.0, 1.0] lies more than 1000 m off the floor plan (x 0 to 10 m, y 0 to 6 m)"),
        (["world", "build", "--floorplan", "PLAN", "--scale", "0.05", "--pilot", "1,1;2,2;3,-2000", "--out", "/tmp/x"],
         "--pilot point 2 at [3.0, -2000.0] lies more than 1000 m off the floor plan"),
        (["world", "build", "--floorplan", "PLAN", "--scale", "0.05", "--spacing", "0.08", "--out", "/tmp/x"],
         "a 0.08 m grid on two_rooms.png gives 6607 connected vertices; the most is 5000: raise --spacing"),
        (["world", "build", "--floorplan", "PLAN", "--scale", "0.05", "--n-aps", "257", "--out", "/tmp/x"],
         "--n-aps: 257 asked for; the most is 256"),
        (["world", "build", "--floorplan", "PLAN", "--scale", "0.05", "--n-pilot", "2001", "--out", "/tmp/x"],
         "--n-pilot: 2001 asked for; the most is 2000"),
        (["world", "build", "--floorplan", "PLAN", "--scale", "0.05", "--spacing", "0.5", "--clearance", "1.8",
          "--n-pilot", "1999", "--out", "/tmp/x"], "--n-pilot 1999: the floor plan has only 1868 free pixels with 1.8 m"),
        (["frobnicate"], "invalid choice"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(capsys, two_rooms_png, tmp_path, argv, message):
    argv = [str(two_rooms_png) if a == "PLAN" else a for a in argv]
    argv = [str(tmp_path / "x") if a == "/tmp/x" else a for a in argv]
    rc, out, err = run(capsys, *argv)
    assert rc == 2
    assert message in err
    assert len(err.strip().splitlines()) == 1 and err.startswith("robot-ipp: error: ")


PLAN_ARGS = ["--world", "area_one", "--start", "0", "--end", "0", "--budget", "30"]


@pytest.mark.parametrize(
    "argv, message",
    [
        (["plan", *PLAN_ARGS, "--planner", "greedy", "--out", "BLOCK/plan.json"], "BLOCK is a file, not a folder"),
        (["plan", *PLAN_ARGS, "--planner", "greedy", "--out", "TMP"], "it is a folder; give the path of a file"),
        (["run", *PLAN_ARGS, "--out-dir", "BLOCK/runs"], "BLOCK is a file, not a folder"),
        (["plan", *PLAN_ARGS, "--checkpoint", "BLOCK/ck.pt"], "BLOCK is a file, not a folder"),
        (["policy", "train", "--world", "area_one", "--budgets", "20", "30", "--out", "BLOCK/p.pt"], "BLOCK is a file, not a folder"),
        (["bench", "paper", "--quick", "--out", "BLOCK/bench"], "BLOCK is a file, not a folder"),
        (["recover", "x.mcap.part", "-o", "BLOCK/x.mcap"], "BLOCK is a file, not a folder"),
        (["world", "build", "--floorplan", "PLAN", "--scale", "0.05", "--out", "BLOCK"], "it is a file; give the path of a folder"),
        (["plan", *PLAN_ARGS, "--planner", "greedy", "--seed", "-1"], "--seed: must be a non-negative integer, got '-1'"),
        (["plan", *PLAN_ARGS, "--planner", "brute", "--time-limit", "-1"], "--time-limit must be >= 0 seconds"),
        (["run", *PLAN_ARGS, "--max-speed", "nan", "--out-dir", "TMP/runs"], "--max-speed must be a positive finite number, got nan"),
        (["run", *PLAN_ARGS, "--timeout", "-5", "--out-dir", "TMP/runs"], "--timeout must be a positive finite number, got -5.0"),
    ],
)
def test_an_output_that_cannot_be_written_is_one_line_before_any_work(capsys, two_rooms_png, tmp_path, argv, message):
    """An --out under a file (or a file path that is a folder): one line and exit 2 at once, not a
    traceback after the planning or training; the check leaves nothing behind. Likewise a
    negative seed (numpy's generators refuse it), a negative brute-force time limit, and a robot
    speed or timeout that is not a positive number (checked before pybullet's import banner)."""
    block = tmp_path / "block"
    block.write_text("a file, not a folder\n")
    before = sorted(tmp_path.rglob("*"))
    subs = {"BLOCK": str(block), "TMP": str(tmp_path), "PLAN": str(two_rooms_png)}
    argv = [subs.get(a.split("/")[0], a.split("/")[0]) + a[len(a.split("/")[0]):] for a in argv]
    rc, _, err = run(capsys, *argv)
    assert rc == 2 and err.count("\n") == 1 and err.startswith("robot-ipp: error: ")
    assert message.replace("BLOCK", str(block)) in err
    assert sorted(tmp_path.rglob("*")) == before and block.read_text() == "a file, not a folder\n"


def test_writable_in_a_folder_that_takes_no_new_files(tmp_path, monkeypatch):
    """A folder where no file can be made (as root every folder takes them, so the probe is made
    to fail): one line naming the folder. A stream written in place (a device, /dev/stdout) is
    enough there; a file, written beside and renamed, is not, even one that exists."""
    import tempfile

    from robot_ipp.cli import _writable

    existing = tmp_path / "s.csv"
    existing.write_text("old\n")

    def refuse(*a, **k):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(tempfile, "TemporaryDirectory", refuse)
    assert str(_writable("/dev/null")) == "/dev/null"
    with pytest.raises(UserError, match=re.escape(f"cannot write {existing}: cannot create files in {tmp_path} (Permission denied)")):
        _writable(existing)
    with pytest.raises(UserError, match="cannot create files in the current folder"):
        _writable("plan.json")


def test_malformed_world_file_and_disconnected_graph(capsys, tmp_path):
    folder = write_world(tmp_path / "w", small_spec())
    (folder / "world.json").write_text("{")
    rc, _, err = run(capsys, "world", "show", str(folder))
    assert rc == 2 and "not valid JSON" in err
    folder = write_world(tmp_path / "d", small_spec(edges=[[0, 1], [2, 3]]))
    rc, _, err = run(capsys, "reward", "--world", str(folder), "--path", "0,1")
    assert rc == 2 and "disconnected" in err


@pytest.mark.parametrize("argv", [
    ["world", "show", "W"],
    ["world", "render", "W", "--layer", "rss", "--out", "OUT.png"],
    ["plan", "--world", "W", "--start", "0", "--end", "3", "--budget", "6", "--planner", "greedy", "--kernel", "fitted"],
    ["plan", "--world", "W", "--start", "0", "--end", "3", "--budget", "6", "--planner", "greedy", "--kernel", "paper"],
    ["reward", "--world", "W", "--path", "0,1"],
    ["run", "--world", "W", "--start", "0", "--end", "3", "--budget", "6", "--planner", "greedy", "--kernel", "paper",
     "--out-dir", "OUT"],
])
@pytest.mark.parametrize("setting, message", [
    ({"n_features": 0}, "world small: field setting 'n_features' must be an integer from 1 to 4096, got 0"),
    ({"tx_power_dbm": 1e5}, "world small: its field settings {'seed': 3, 'tx_power_dbm': 100000.0} give RSS values beyond "
                            "+-10000 dB; use settings of the size of the FieldParams defaults"),
])
def test_a_bad_field_setting_is_one_line_in_every_command(capsys, tmp_path, argv, setting, message):
    """Every command that loads a world checks its field settings, and the RSS they give at its
    vertices and pilots, also those that draw nothing from the field (`world show`, planning with
    the paper kernel), so that `run` does not plan before its simulation refuses them."""
    folder = write_world(tmp_path / "w", small_spec(field={"seed": 3, **setting}))
    argv = [str(folder) if a == "W" else str(tmp_path / a) if a.startswith("OUT") else a for a in argv]
    rc, out, err = run(capsys, *argv)
    assert rc == 2 and out == ""
    assert err == f"robot-ipp: error: {message}\n"
    assert not (tmp_path / "OUT.png").exists() and not (tmp_path / "OUT").exists()


@pytest.mark.parametrize("argv, target, owner", [
    (["plan", "--world", "W", "--start", "0", "--end", "3", "--budget", "6", "--planner", "greedy", "--out", "W/world.json"],
     "world file", "W"),
    (["plan", "--world", "W", "--start", "0", "--end", "3", "--budget", "6", "--planner", "greedy", "--out",
      "W/sub/../floorplan.png"], "floor plan", "W"),
    (["world", "render", "W", "--out", "W/floorplan.png"], "floor plan", "W"),
    (["world", "render", "W", "--out", "LINK"], "floor plan", "W"),
    (["world", "render", "W", "--out", "W/world.json"], "world file", "W"),
    (["curves", "W", "--out", "W/floorplan.png"], "floor plan", "W"),
    (["validate", "W/x.mcap", "--png", "W/floorplan.png"], "floor plan", "W"),
    (["inspect", "W/x.mcap", "--render", "W/floorplan.png"], "floor plan", "W"),
    (["inspect", "W/x.mcap", "--csv", "W/world.json"], "world file", "W"),
    (["world", "render", "S", "--out", "S/maps/plan.png"], "floor plan", "S"),  # a floor plan in a subfolder
    (["world", "render", "L", "--out", "L/floorplan.png"], "floor plan", "L"),  # a world whose floor plan is a link
    (["plan", "--world", "L", "--start", "0", "--end", "3", "--budget", "6", "--planner", "greedy", "--out",
      "L/world.json"], "world file", "L"),  # a world whose world file is a link
])
def test_no_output_writes_over_a_worlds_own_files(capsys, tmp_path, argv, target, owner):
    """world.json and the floor plan it names are never an output, nor a link to them, nor (in a
    world made of links) the link: one line and exit 2, every file byte for byte as it was."""
    folder = write_world(tmp_path / "w", small_spec())
    (folder / "sub").mkdir()
    (tmp_path / "link.png").symlink_to(folder / "floorplan.png")
    sub = write_world(tmp_path / "s", small_spec(floorplan={"image": "maps/plan.png", "resolution": 0.05}))
    (sub / "maps").mkdir()
    (sub / "floorplan.png").rename(sub / "maps" / "plan.png")
    linked = tmp_path / "l"
    linked.mkdir()
    (linked / "floorplan.png").symlink_to(folder / "floorplan.png")
    (tmp_path / "shared.json").write_text((folder / "world.json").read_text())
    (linked / "world.json").symlink_to(tmp_path / "shared.json")
    files = [folder / "world.json", folder / "floorplan.png", sub / "maps" / "plan.png", tmp_path / "shared.json"]
    before = {f: f.read_bytes() for f in files}
    subs = {"W": folder, "S": sub, "L": linked}
    argv = [str(tmp_path / "link.png") if a == "LINK" else str(subs[a[0]]) + a[1:] if a[:1] in subs and a[1:2] in ("", "/")
            else a for a in argv]
    rc, out, err = run(capsys, *argv)
    assert rc == 2 and err.count("\n") == 1
    assert err.startswith("robot-ipp: error: cannot write ") and f"it is the {target} of the world in {subs[owner]};" in err
    assert {f: f.read_bytes() for f in files} == before
    assert (linked / "floorplan.png").is_symlink() and (linked / "world.json").is_symlink()


@pytest.mark.parametrize("argv, there, writes", [
    (["plan", *PLAN_ARGS, "--planner", "greedy", "--out", "REC"], "an MCAP recording", "a JSON file"),
    (["plan", *PLAN_ARGS, "--planner", "rl", "--episodes", "20", "--checkpoint", "PLAN"], "a JSON file", "a checkpoint"),
    (["world", "render", "area_one", "--out", "CK"], "a checkpoint", "a PNG figure"),
    (["world", "render", "area_one", "--out", "REC"], "an MCAP recording", "a PNG figure"),
    (["curves", "TMP", "--out", "REC"], "an MCAP recording", "a PNG figure"),
    (["policy", "train", "--world", "area_one", "--budgets", "20", "30", "--episodes", "10", "--out", "FIG"],
     "a PNG figure", "a checkpoint"),
    (["simulate", "--plan", "PLAN", "--out", "CK"], "a checkpoint", "an MCAP recording"),
    (["recover", "REC", "-o", "PLAN"], "a JSON file", "an MCAP recording"),
])
def test_an_output_never_replaces_another_kind_of_robot_ipp_file(capsys, tmp_path, argv, there, writes):
    """A recording, checkpoint, plan or figure already at an output's path, of another kind than
    the output (a figure over a recording, a plan over a checkpoint): one line, kept as it was."""
    files = {"REC": (tmp_path / "keep.mcap", b"\x89MCAP0\r\n" + bytes(100)),
             "CK": (tmp_path / "keep.pt", b"PK\x03\x04" + bytes(100)),
             "PLAN": (tmp_path / "keep.json", None),  # a real plan (simulate reads it first)
             "FIG": (tmp_path / "keep.png", b"\x89PNG\r\n\x1a\n" + bytes(100))}
    assert run(capsys, "plan", *PLAN_ARGS, "--planner", "greedy", "--quiet", "--out", str(files["PLAN"][0]))[0] == 0
    files["PLAN"] = (files["PLAN"][0], files["PLAN"][0].read_bytes())
    for f, data in files.values():
        f.write_bytes(data)
    argv = [str(files[a][0]) if a in files else str(tmp_path) if a == "TMP" else a for a in argv]
    rc, out, err = run(capsys, *argv)
    assert rc == 2 and err.count("\n") == 1 and f"it is {there}, and this writes {writes}; give another path" in err
    assert all(f.read_bytes() == data for f, data in files.values())


def test_a_stream_written_in_place_is_not_judged_by_the_file_behind_it(tmp_path):
    """`inspect --csv /dev/stdout >> log.json` appends and loses nothing: a path under /dev or
    /proc written in place is not refused for the kind of file it leads to; the file's own name is."""
    import os

    from robot_ipp.cli import _writable

    log = tmp_path / "log.json"
    log.write_text('{"older": "lines"}\n')
    fd = os.open(log, os.O_WRONLY | os.O_APPEND)
    try:
        stream = f"/proc/self/fd/{fd}"
        assert str(_writable(stream, kind="a CSV table")) == stream
    finally:
        os.close(fd)
    with pytest.raises(UserError, match="it is a JSON file, and this writes a CSV table"):
        _writable(log, kind="a CSV table")


def test_an_output_of_the_same_kind_is_written_over(capsys, tmp_path):
    out = tmp_path / "p.json"
    out.write_text(json.dumps({"an": "older plan"}))
    assert run(capsys, "plan", *PLAN_ARGS, "--planner", "greedy", "--quiet", "--out", str(out))[0] == 0
    assert json.loads(out.read_text())["planner"] == "greedy"


def test_a_figure_is_never_saved_over_a_worlds_floor_plan(tmp_path):
    """The figures' own writer refuses too (bench and validation figures reach it without the CLI)."""
    import matplotlib.pyplot as plt

    from robot_ipp.plots import _save

    folder = write_world(tmp_path / "w", small_spec())
    before = (folder / "floorplan.png").read_bytes()
    with pytest.raises(UserError, match="it is the floor plan of the world in"):
        _save(plt.figure(), folder / "floorplan.png")
    assert (folder / "floorplan.png").read_bytes() == before and not plt.get_fignums()
    assert _save(plt.figure(), folder / "other.png").is_file()  # beside them is fine


@pytest.mark.parametrize("argv, what", [
    (["inspect", "D"], "recording"),
    (["recover", "D", "-o", "OUT"], "recording"),
    (["world", "build", "--floorplan", "D", "--scale", "0.05", "--out", "OUT"], "floor plan"),
    (["plan", *PLAN_ARGS, "--planner", "rl", "--episodes", "10", "--init-from", "D"], "checkpoint"),
    (["simulate", "--plan", "D", "--out", "OUT"], "plan file"),
])
def test_an_input_that_is_a_folder_is_called_one(capsys, tmp_path, argv, what):
    """Not "does not exist", which it does."""
    d = tmp_path / "d.mcap"
    d.mkdir()
    rc, _, err = run(capsys, *[str(d) if a == "D" else str(tmp_path / "out") if a == "OUT" else a for a in argv])
    assert rc == 2 and err.startswith(f"robot-ipp: error: {what} {d} is a folder, not a file") and err.count("\n") == 1


def test_the_learning_curve_beside_a_plan_is_checked_before_planning(capsys, tmp_path):
    """A folder where the plan's learning curve goes: an RL plan, which would write the curve there,
    is told it is a folder; a greedy plan, which would remove an earlier plan's curve, is told it
    is no learning curve. Both before planning."""
    (tmp_path / "q.curve.csv").mkdir()
    for planner, message in (("rl", "it is a folder; give the path of a file"),
                             ("greedy", "q.curve.csv is there and is not a learning curve")):
        rc, _, err = run(capsys, "plan", *PLAN_ARGS, "--planner", planner, "--quiet", "--out", str(tmp_path / "q.json"))
        assert rc == 2 and message in err and err.count("\n") == 1, planner
    assert sorted(p.name for p in tmp_path.iterdir()) == ["q.curve.csv"]


def test_reward_of_a_walk_of_more_samples_than_the_gp_holds_is_one_line(capsys):
    path = ",".join(["0", "1"] * 2500)  # 4999 steps of 2.5 m: 25000 samples at d = 0.5 m
    rc, _, err = run(capsys, "reward", "--world", "area_one", "--path", path)
    assert rc == 2 and "--path, a walk of 12497.5 m is up to 2.5e+04 samples" in err and err.count("\n") == 1


def test_an_unreadable_file_is_pointed_to_recover_only_when_it_is_an_mcap(capsys, tmp_path):
    plan = tmp_path / "p.json"
    plan.write_text("{}")
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(b"\x89MCAP0\r\n" + bytes(40))
    rc, _, err = run(capsys, "inspect", str(plan))
    assert rc == 2 and "recover" not in err and "is not a readable MCAP recording" in err
    rc, _, err = run(capsys, "inspect", str(cut))
    assert rc == 2 and "if it was cut short, salvage it with: robot-ipp recover" in err


def test_console_script_no_traceback(tmp_path):
    """The installed entry point: bad input is one stderr line, exit 2, no traceback."""
    r = subprocess.run([sys.executable, "-m", "robot_ipp.cli", "reward", "--world", "area_one", "--path", "0,5"],
                       capture_output=True, text=True, cwd=REPO)
    assert r.returncode == 2 and "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
    r = subprocess.run([sys.executable, "-m", "robot_ipp.cli", "reward", "--world", "area_one", "--path", "0,1,3", "--json"],
                       capture_output=True, text=True, cwd=REPO)
    assert r.returncode == 0 and json.loads(r.stdout)["cost"] == 5.0


def test_ci_runs_the_readme_test_command():
    readme = (REPO / "README.md").read_text().splitlines()
    i = readme.index("<!-- test-command -->")
    assert readme[i + 1] == "```bash" and "pytest" in readme[i + 2]
    assert "<!-- test-command -->" in (REPO / ".ci" / "run").read_text()


@pytest.mark.parametrize("argv, line", [
    (["plan", "--world", "area_one"],
     "the following arguments are required: --start, --end, --budget (see `robot-ipp plan --help`)"),
    (["plan", *PLAN_ARGS, "--planner", "greedy", "--seed", "abc"],
     "argument --seed: must be a non-negative integer, got 'abc' (see `robot-ipp plan --help`)"),
    (["world", "build", "--floorplan", "PLAN", "--scale", "0.05", "--seed", "1.5", "--out", "/tmp/x"],
     "argument --seed: must be a non-negative integer, got '1.5' (see `robot-ipp world build --help`)"),
    (["reward", "--world", "area_one", "--path", " "], "the path is empty; give at least one vertex id, e.g. --path 0,1,0"),
    (["policy", "train", "--world", "W", "--budgets", "6", "8", "--ends", "0,x", "--out", "/tmp/p.pt"],
     "--ends must be comma-separated vertex ids such as 0,5,26, got '0,x'"),  # the flag is named as given
    (["world", "render", "W", "--layer", "rss", "--ap", "1", "--out", "/tmp/x.png"],
     "--ap must be 'max' or an AP index 0-0"),  # the small world has one access point
    (["world", "build", "--floorplan", "PLAN", "--scale", "0.05", "--pilot", "1,1;2,2", "--out", "/tmp/x"],
     "a world needs at least 3 pilot locations to fit its kernel, got 2"),  # --pilot counts, not --n-pilot's default
    (["world", "render", "W", "--ap", "0", "--out", "/tmp/x.png"],
     "--ap 0 picks the access point of --layer rss, not of --layer entropy; add --layer rss or drop --ap"),
    (["world", "render", "W", "--layer", "none", "--ap", "max", "--out", "/tmp/x.png"],
     "--ap max picks the access point of --layer rss, not of --layer none; add --layer rss or drop --ap"),
    (["world", "build", "--floorplan", "PLAN", "--scale", "0.05", "--name", " ", "--out", "/tmp/x"],
     "--name must name the world, got ' '; leave it out to name it after --out's folder"),  # not the folder's name
])
def test_a_bad_input_line_is_exactly_this(capsys, two_rooms_png, tmp_path, argv, line):
    """The whole line: a usage error names the command's --help, a --seed that is no integer is
    refused (not taken as 0), a --path of blanks is empty, --ap names the range there is, and the
    pilot locations given are what is counted; nothing is written."""
    world = write_world(tmp_path / "w", small_spec())
    subs = {"PLAN": str(two_rooms_png), "W": str(world)}
    argv = [subs.get(a, str(tmp_path / a[5:]) if a.startswith("/tmp/") else a) for a in argv]
    before = sorted(tmp_path.rglob("*"))
    rc, out, err = run(capsys, *argv)
    assert (rc, out, err) == (2, "", f"robot-ipp: error: {line}\n")
    assert sorted(tmp_path.rglob("*")) == before


def test_seed_0_given_and_one_access_point_are_accepted(capsys, two_rooms_png, tmp_path):
    """The bounds are inclusive: --seed 0 is a seed (the default, also when given) and --n-aps 1
    (the least) builds a world of one access point."""
    rc, text, err = run(capsys, "plan", *PLAN_ARGS, "--planner", "greedy", "--quiet", "--json", "--seed", "0")
    assert rc == 0 and json.loads(text)["seed"] == 0, err
    out = tmp_path / "one_ap"
    rc, _, err = run(capsys, "world", "build", "--floorplan", str(two_rooms_png), "--scale", "0.05", "--spacing", "1.0",
                     "--n-aps", "1", "--n-pilot", "3", "--seed", "0", "--out", str(out))
    assert rc == 0, err
    d = json.loads((out / "world.json").read_text())
    assert len(d["access_points"]) == 1 and len(d["pilot"]) == 3


def test_render_of_a_world_folder_goes_to_recordings_by_default(capsys, tmp_path, monkeypatch):
    """`world render PATH/TO/w` without --out writes recordings/w.png (the folder's name), not
    a file beside the world folder that an absolute PATH would make."""
    folder = write_world(tmp_path / "worlds" / "w", small_spec())
    monkeypatch.chdir(tmp_path)
    rc, out, err = run(capsys, "world", "render", str(folder), "--layer", "none")
    assert rc == 0, err
    assert out == "wrote recordings/w.png\n" and (tmp_path / "recordings" / "w.png").read_bytes()[:4] == b"\x89PNG"
    assert sorted(p.name for p in (tmp_path / "worlds").iterdir()) == ["w"]


def test_an_ap_out_of_range_is_refused_before_the_field_is_computed(capsys, tmp_path, monkeypatch):
    """`world render --layer rss --ap 99` on a world of 10 access points: the line comes before
    the RSS of the whole map grid is computed (seconds on area_one), and nothing is written."""
    from robot_ipp.field import RSSField

    value = RSSField.value

    def no_map_field(self, pts, *a, **k):  # the world's own check reads it at its 27 vertices and pilot points
        assert len(pts) < 1000, "computed the field over the map grid before refusing --ap"
        return value(self, pts, *a, **k)

    monkeypatch.setattr(RSSField, "value", no_map_field)
    for ap in ("99", "10", "-1", "x"):
        rc, out, err = run(capsys, "world", "render", "area_one", "--layer", "rss", "--ap", ap,
                           "--out", str(tmp_path / "r.png"))
        assert (rc, out, err) == (2, "", "robot-ipp: error: --ap must be 'max' or an AP index 0-9\n"), ap
    assert list(tmp_path.iterdir()) == []


def test_world_list_is_sorted_one_name_a_line(capsys, tmp_path, monkeypatch):
    """`world list` prints the worlds' names sorted, one a line (--json: the same list), and says
    where it looked when there are none."""
    import robot_ipp.world as world_mod

    names = ["zeta", "alpha", "mid", "beta", "omega", "kappa"]
    for n in names:
        write_world(tmp_path / "worlds" / n, small_spec(name=n))
    (tmp_path / "worlds" / "not_a_world").mkdir()
    monkeypatch.setattr(world_mod, "WORLDS_DIR", tmp_path / "worlds")
    assert run(capsys, "world", "list") == (0, "\n".join(sorted(names)) + "\n", "")
    assert run(capsys, "world", "list", "--json") == (0, json.dumps(sorted(names)) + "\n", "")
    monkeypatch.setattr(world_mod, "WORLDS_DIR", tmp_path / "none")
    assert run(capsys, "world", "list") == (0, f"no worlds in {tmp_path / 'none'}\n", "")
    assert run(capsys, "world", "list", "--json") == (0, "[]\n", "")


def test_world_show_text_is_the_worlds_counts_kernel_and_description(capsys, tmp_path):
    """The text of `world show`: counts of vertices, edges, access points and pilot locations (each
    a different number here), the sampling interval, the kernel preset's values and the description."""
    spec = small_spec(edges=[[0, 1], [0, 2], [1, 3], [2, 3], [0, 3]], access_points=[[8.0, 3.0], [6.0, 1.0]],
                      description="the left room")
    spec["kernel"]["paper"] = {"name": "exponential", "variance": 50.0, "lengthscale": 4.5, "noise_variance": 1.25}
    folder = write_world(tmp_path / "w", spec)
    assert run(capsys, "world", "show", str(folder)) == (0, (
        "small: 4 vertices, 5 edges, d = 0.5 m, 2 access points, 3 pilot locations\n"
        "kernel: exponential, variance 50 dB^2, lengthscale 4.5 m, noise 1.25 dB^2\nthe left room\n"), "")


def test_world_show_gives_the_kernel_asked_for(capsys, area_one):
    """--kernel fitted shows the fit to the pilot data, not the world's default (the paper's)."""
    from robot_ipp.reward import world_kernel

    for preset in ("fitted", "paper"):
        rc, out, _ = run(capsys, "world", "show", "area_one", "--json", "--kernel", preset)
        assert rc == 0 and json.loads(out)["kernel"] == world_kernel(area_one, preset).to_json()
    assert world_kernel(area_one, "fitted").to_json() != world_kernel(area_one, "paper").to_json()


def test_world_render_draws_each_layer_of_its_values(capsys, tmp_path, monkeypatch, area_one):
    """What `world render` hands render_map, against the library: --layer entropy is the pilot
    posterior's entropy 0.5 log(2 pi e (var + noise)) of the kernel asked for (magma); rss the
    strongest AP's RSS (also --ap max), or one AP's with --ap J (viridis); none no layer."""
    import robot_ipp.plots as plots
    from robot_ipp.field import RSSField
    from robot_ipp.reward import pilot_posterior, world_kernel

    got = {}

    def capture(world, out, layer=None, layer_label="", cmap="viridis", **kw):
        got.update(layer=layer, cmap=cmap)
        return Path(out)

    monkeypatch.setattr(plots, "render_map", capture)
    pts, _, _ = plots.map_grid(area_one)
    rss = RSSField(area_one).value(pts)
    kernel = world_kernel(area_one, "fitted")
    _, var = pilot_posterior(area_one, kernel).predict(pts, full_cov=False)
    entropy = 0.5 * np.log(2 * np.pi * np.e * (var + kernel.noise))  # noise_variance + jitter
    out = str(tmp_path / "m.png")
    cases = [(["--layer", "entropy", "--kernel", "fitted"], entropy, "magma"),
             (["--layer", "rss"], rss.max(axis=1), "viridis"), (["--layer", "rss", "--ap", "max"], rss.max(axis=1), "viridis"),
             (["--layer", "rss", "--ap", "3"], rss[:, 3], "viridis"), (["--layer", "none"], None, "viridis")]
    for argv, layer, cmap in cases:
        got.clear()
        assert run(capsys, "world", "render", "area_one", "--out", out, *argv) == (0, f"wrote {out}\n", ""), argv
        assert got["cmap"] == cmap, argv
        if layer is None:
            assert got["layer"] is None
        else:
            assert np.allclose(got["layer"], layer, rtol=0, atol=1e-9), argv


def test_world_build_passes_every_option_on_and_reports_the_world(capsys, two_rooms_png, tmp_path):
    """`world build` with every option away from its default writes the world build_world writes
    for the same settings and seed, byte for byte; its line counts what the file holds."""
    from robot_ipp.world import BuildParams, build_world

    out = tmp_path / "cli"
    rc, text, err = run(capsys, "world", "build", "--floorplan", str(two_rooms_png), "--scale", "0.05", "--spacing", "0.75",
                        "--origin", "2,-1", "--clearance", "0.25", "--diagonal", "--sample-interval", "0.25",
                        "--aps", "3.2345,2.5;11.125,4.0", "--n-pilot", "4", "--seed", "5", "--name", "mine", "--out", str(out))
    assert rc == 0, err
    build_world(two_rooms_png, 0.05, tmp_path / "lib", BuildParams(spacing=0.75, clearance=0.25, diagonal=True,
                                                                    sample_interval=0.25, n_pilot=4),
                np.random.default_rng(5), origin=(2.0, -1.0), access_points=np.array([[3.2345, 2.5], [11.125, 4.0]]),
                name="mine")
    assert (out / "world.json").read_bytes() == (tmp_path / "lib" / "world.json").read_bytes()
    spec = json.loads((out / "world.json").read_text())
    assert spec["floorplan"]["origin"] == [2.0, -1.0] and spec["name"] == "mine" and spec["sample_interval"] == 0.25
    assert text == (f"wrote {out / 'world.json'}: {len(spec['vertices'])} vertices, {len(spec['edges'])} edges, "
                    "2 access points, 4 pilot locations\n")
    assert len(spec["vertices"]) != len(spec["edges"])


def test_reward_text_is_the_walks_mi_samples_and_cost(capsys, area_one):
    """The text of `reward`: f_D to 6 decimals, the samples (cost / d + 1 on a walk of whole
    steps of d), the cost, the world and the kernel."""
    mi = RewardModel.for_world(area_one, "paper").f_direct([0, 1, 3, 1, 0])
    assert run(capsys, "reward", "--world", "area_one", "--path", "0,1,3,1,0") == (
        0, f"f_D = {mi:.6f} nats over 21 samples, cost 10.00 m (area_one, exponential kernel)\n", "")
