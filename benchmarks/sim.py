"""Simulation benchmark: real-time factor at 240 Hz and MCAP bytes per metre driven.

    python benchmarks/sim.py            # area_one 30 m tour (brute-force optimum) and area_two 0 -> 60
    python benchmarks/sim.py --repeat 3

Target: real-time factor >= 40x with the shipped robot (diffbot), logging included.
"""

from __future__ import annotations

import argparse
import platform
import tempfile
from pathlib import Path

import numpy as np

from robot_ipp.field import RSSField
from robot_ipp.log import McapRecorder
from robot_ipp.planners import Problem, run_planner
from robot_ipp.reward import RewardModel
from robot_ipp.sim.mission import MissionParams, run_mission
from robot_ipp.sim.physics import SOLVER_ITERATIONS, TIME_STEP
from robot_ipp.sim.records import MissionResult, MissionSink
from robot_ipp.world import load_world


def cases():
    w1 = load_world("area_one")
    m1 = RewardModel.for_world(w1, "paper")
    yield "area_one", w1, m1, run_planner("brute", Problem(m1, 0, 0, 30.0), np.random.default_rng(0)).path
    w2 = load_world("area_two")
    yield "area_two", w2, RewardModel.for_world(w2, "paper"), w2.shortest_path(0, 60)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--robot", default="diffbot")
    args = ap.parse_args(argv)
    if args.repeat < 1:
        ap.error(f"--repeat must be >= 1, got {args.repeat}")
    print(f"machine: {platform.machine()} {platform.processor() or ''}, physics {1 / TIME_STEP:.0f} Hz, "
          f"{SOLVER_ITERATIONS} solver iterations, robot {args.robot}")
    print(f"{'world':9} {'logging':8} {'driven [m]':>10} {'sim [s]':>8} {'wall [s]':>8} {'RTF':>6} {'samples':>7} "
          f"{'MCAP [kB]':>9} {'B/m':>7}")
    params = MissionParams(robot=args.robot)
    with tempfile.TemporaryDirectory() as tmp:
        for name, world, model, path in cases():
            for logging in (False, True):
                best: tuple[MissionResult, int] | None = None
                for r in range(args.repeat):
                    out = Path(tmp) / f"{name}-{r}.mcap"
                    sink = McapRecorder(out, {"mission": {"bench": "1"}}, {}) if logging else MissionSink()
                    res = run_mission(world, world.vertices[path], RSSField(world), model.kernel,
                                      np.random.default_rng(r), params, sink, path=path)
                    assert res.status == "completed", res.reason
                    size = out.stat().st_size if logging else 0
                    if best is None or res.wall_s < best[0].wall_s:
                        best = (res, size)
                assert best is not None  # --repeat >= 1
                res, size = best
                bpm = f"{size / res.distance_m:7.0f}" if logging else f"{'-':>7}"
                kb = f"{size / 1e3:9.0f}" if logging else f"{'-':>9}"
                print(f"{name:9} {'mcap' if logging else 'none':8} {res.distance_m:10.2f} {res.duration_s:8.1f} "
                      f"{res.wall_s:8.2f} {res.real_time_factor:6.1f} {len(res.samples):7d} {kb} {bpm}", flush=True)


if __name__ == "__main__":
    main()
