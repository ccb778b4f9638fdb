"""Shared fixtures: small synthetic floor plans and the shipped worlds (loaded once)."""

from __future__ import annotations

import importlib.util
import json
import os
import signal
import subprocess
import time
import types
from pathlib import Path

if os.environ.get("PYTEST_XDIST_WORKER"):  # pytest -n N: N workers share the cores, one thread each
    for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ.setdefault(_var, "1")

import numpy as np
import pytest

from robot_ipp.floorplan import FREE, HEAVY, LIGHT, save_floorplan
from robot_ipp.world import load_world

REPO = Path(__file__).resolve().parent.parent
BENCH = REPO / "benchmarks"


def load_benchmark(name: str) -> types.ModuleType:
    """The script ``benchmarks/NAME.py`` as a module (the folder is no package)."""
    spec = importlib.util.spec_from_file_location(name, BENCH / f"{name}.py")
    if spec is None or spec.loader is None:
        raise FileNotFoundError(BENCH / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def v1(**over) -> dict:
    """The RL options of a run of the v1 defaults (``RLOptions.V1``, the defaults before
    2026-12-18) with ``over`` (given then as changes to them), in today's terms: each option that
    differs from today's defaults, as a kept run's cell names them."""
    from robot_ipp.planners import beyond_defaults
    from robot_ipp.planners.rl import RLOptions

    return beyond_defaults("rl", {**RLOptions.V1, **over})


def v2(**over) -> dict:
    """The RL options of a run of the v2 defaults (the defaults from 2026-12-18 to 2026-12-24, whose
    climb was the classic one: ``RLOptions.V2``) with ``over``, in today's terms, as a kept run's
    cell names them."""
    from robot_ipp.planners import beyond_defaults
    from robot_ipp.planners.rl import RLOptions

    return beyond_defaults("rl", {**RLOptions.V2, **over})


def start_foreground_job(argv: list[str], **kw) -> subprocess.Popen:
    """Start ``argv`` as a terminal's foreground job would run: in its own process group (so
    ``ctrl_c`` reaches it and its workers together, as Ctrl-C does) and with SIGINT's default
    action, also when pytest itself was started in the background by a script, where the shell
    makes SIGINT ignored and the child would inherit that (POSIX: asynchronous lists ignore
    SIGINT without job control)."""
    old = signal.getsignal(signal.SIGINT)
    if old == signal.SIG_IGN:  # a handler (not an ignore) is reset to the default action by exec
        signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        return subprocess.Popen(argv, cwd=REPO, process_group=0, **kw)
    finally:
        signal.signal(signal.SIGINT, old)


def ctrl_c(proc: subprocess.Popen) -> None:
    """What a terminal's Ctrl-C does: SIGINT to every process of the job's group."""
    os.killpg(proc.pid, signal.SIGINT)


def job_alive(proc: subprocess.Popen, wait_s: float = 0.0) -> bool:
    """Whether any process of the job's group is still running after ``wait_s`` seconds."""
    deadline = time.time() + wait_s
    while True:
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            return False
        if time.time() >= deadline:
            return True
        time.sleep(0.1)


@pytest.fixture(scope="session")
def area_one():
    return load_world("area_one")


@pytest.fixture(scope="session")
def area_two():
    return load_world("area_two")


def two_rooms_labels(res: float = 0.05) -> np.ndarray:
    """A 10 m x 6 m plan: heavy envelope, a light partition at x = 5 m with a 1.5 m door."""
    h, w = int(6 / res), int(10 / res)
    lab = np.full((h, w), FREE, dtype=np.uint8)
    t = int(0.2 / res)
    lab[:t, :] = lab[-t:, :] = HEAVY
    lab[:, :t] = lab[:, -t:] = HEAVY
    c = int(5 / res)
    lab[:, c - 2 : c + 2] = LIGHT
    door0, door1 = int(2.25 / res), int(3.75 / res)  # rows from the top: y = 3.75 .. 2.25 m
    lab[door0:door1, c - 2 : c + 2] = FREE
    return lab


@pytest.fixture
def two_rooms_png(tmp_path) -> Path:
    p = tmp_path / "two_rooms.png"
    save_floorplan(p, two_rooms_labels())
    return p


def write_world(folder: Path, spec: dict, labels: np.ndarray | None = None) -> Path:
    """Write a world folder with a floor plan (default: two rooms) and world.json."""
    folder.mkdir(parents=True, exist_ok=True)
    save_floorplan(folder / "floorplan.png", two_rooms_labels() if labels is None else labels)
    (folder / "world.json").write_text(json.dumps(spec))
    return folder


def small_spec(**over) -> dict:
    """A valid 4-vertex world in the two-rooms plan (all in the left room)."""
    spec = {
        "name": "small",
        "floorplan": {"image": "floorplan.png", "resolution": 0.05, "origin": [0.0, 0.0]},
        "vertices": [[1.0, 1.0], [3.0, 1.0], [1.0, 3.0], [3.0, 3.0]],
        "edges": [[0, 1], [0, 2], [1, 3], [2, 3]],
        "sample_interval": 0.5,
        "access_points": [[8.0, 3.0]],
        "pilot": [[2.0, 2.0], [1.5, 4.0], [4.0, 4.5]],
        "kernel": {"default": "paper", "paper": {"name": "exponential", "variance": 50.0, "lengthscale": 4.0,
                                                  "noise_variance": 1.0}},
        "field": {"seed": 3},
    }
    spec.update(over)
    return spec
