"""The values a mission records and validate reports, against oracles computed here: the MCAP
decoded with the mcap reader and the foxglove schemas (not read_run) and compared with what the
mission handed its recorder; validate's entropies, errors and comparison walk recomputed with
numpy from the recording, the world's pilot data and its ground-truth field."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from foxglove_schemas_protobuf.Grid_pb2 import Grid
from foxglove_schemas_protobuf.PackedElementField_pb2 import PackedElementField
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from mcap.reader import make_reader

from robot_ipp.cli import main
from robot_ipp.field import RSSField, pilot_data
from robot_ipp.log import McapRecorder, RunLog, read_run
from robot_ipp.reward import RewardModel
from robot_ipp.validate import validate_run
from robot_ipp.world import load_world

LOOP = [0, 1, 3, 2, 0]  # area_one's 10 m square loop: about 35 s simulated, 21 samples
BUDGET = 10.0
STATE_HZ = 20.0  # MissionParams' default pose rate
SEED = 3


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """One 10 m loop simulated in-process (the recorder's grid, state and finish calls captured on
    the way), its MCAP decoded topic by topic, and validate's report of it."""
    world = load_world("area_one")
    plan = {"planner": "brute", "world": "area_one", "start": LOOP[0], "end": LOOP[-1], "budget": BUDGET,
            "path": LOOP, "mi": RewardModel.for_world(world, "paper").f(LOOP), "cost": world.check_path(LOOP),
            "kernel": {"preset": "paper"}}
    d = tmp_path_factory.mktemp("recorded")
    (d / "plan.json").write_text(json.dumps(plan))
    rec = d / "loop.mcap"
    seen: dict[str, list] = {"grid": [], "state": [], "finish": []}
    grid, state, finish = McapRecorder.grid, McapRecorder.state, McapRecorder.finish

    def grid_(self, t, g):
        seen["grid"].append((t, g))
        grid(self, t, g)

    def state_(self, t, pos, quat, yaw, cmd, wheels, distance):
        seen["state"].append((t, tuple(pos), yaw, tuple(cmd), distance))
        state(self, t, pos, quat, yaw, cmd, wheels, distance)

    def finish_(self, t, result):
        seen["finish"].append(result)
        finish(self, t, result)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(McapRecorder, "grid", grid_)
        mp.setattr(McapRecorder, "state", state_)
        mp.setattr(McapRecorder, "finish", finish_)
        assert main(["simulate", "--plan", str(d / "plan.json"), "--out", str(rec), "--seed", str(SEED), "--quiet"]) == 0
    msgs: dict[str, list] = {}
    with open(rec, "rb") as fh:
        for _, ch, m in make_reader(fh).iter_messages():
            msgs.setdefault(ch.topic, []).append(m)
    run = read_run(rec)
    return {"world": world, "plan": plan, "rec": rec, "seen": seen, "msgs": msgs, "run": run,
            "report": validate_run(run)}


# ------------------------------------------------------------------------------ oracles


def _exponential(k: dict, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The exponential (Matern-1/2) covariance of a report's kernel JSON, written out here."""
    assert k["name"] == "exponential"  # area_one's paper kernel, and so every kernel fitted to it
    r = np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(-1))
    return k["variance"] * np.exp(-r / k["lengthscale"])


def _s2(k: dict) -> float:
    return k["noise_variance"] + k["jitter"]


def _posterior_mean(k: dict, x: np.ndarray, y: np.ndarray, xs: np.ndarray) -> np.ndarray:
    """The GP posterior mean (N, APs) at xs with each AP's constant mean at its GLS estimate."""
    kxx = _exponential(k, x, x) + _s2(k) * np.eye(len(x))
    ones = np.ones(len(x))
    w = np.linalg.solve(kxx, ones)
    m = (w @ y) / (w @ ones)
    return m + _exponential(k, xs, x) @ np.linalg.solve(kxx, y - m)


def _entropy(k: dict, xv: np.ndarray, x: np.ndarray) -> float:
    """0.5 ln|2 pi e (Sigma_VV|x + s2 I)| [nats]: the joint entropy of noisy readings at xv given x."""
    kxx = _exponential(k, x, x) + _s2(k) * np.eye(len(x))
    kvx = _exponential(k, xv, x)
    cov = _exponential(k, xv, xv) - kvx @ np.linalg.solve(kxx, kvx.T)
    sign, logdet = np.linalg.slogdet(2 * np.pi * np.e * (cov + _s2(k) * np.eye(len(xv))))
    assert sign > 0
    return 0.5 * float(logdet)


def _mi(k: dict, xv: np.ndarray, xa: np.ndarray) -> float:
    """MI(y_V; y_A) = H(y_V) - H(y_V | y_A) [nats] of noisy readings, with numpy."""
    prior = 0.5 * np.linalg.slogdet(2 * np.pi * np.e * (_exponential(k, xv, xv) + _s2(k) * np.eye(len(xv))))[1]
    return float(prior) - _entropy(k, xv, xa)


def _samples(recorded) -> tuple[np.ndarray, np.ndarray]:
    """The /wifi/rss records decoded here: positions (n, 2) and readings (n, APs)."""
    recs = [json.loads(m.data) for m in recorded["msgs"]["/wifi/rss"]]
    return np.array([(r["x"], r["y"]) for r in recs]), np.array([r["rss"] for r in recs])


def _grid_fields(msg: Grid) -> dict[str, np.ndarray]:
    """Each float32 field of a foxglove Grid as a (rows, cols) array, found by its name and offset."""
    rows = len(msg.data) // msg.row_stride
    out = {}
    for f in msg.fields:
        assert f.type == PackedElementField.FLOAT32
        out[f.name] = np.ndarray((rows, msg.column_count), dtype="<f4", buffer=msg.data, offset=f.offset,
                                 strides=(msg.row_stride, msg.cell_stride)).copy()
    return out


# ------------------------------------------------------------------------------ validate


def test_rmse_and_mae_are_recomputed_from_the_recording_and_the_true_field(recorded):
    """rmse/mae before and after = sqrt(mean err^2) / mean |err| of the posterior mean at the
    vertices, under the report's own kernels (pilot only; pilot + recorded samples), against
    RSSField's ground truth: guards the square root of the RMSE."""
    world, v = recorded["world"], recorded["report"]
    xd, yd = pilot_data(world)
    xs, ys = _samples(recorded)
    truth = RSSField(world).value(world.vertices)
    for when, x, y in (("before", xd, yd), ("after", np.concatenate([xd, xs]), np.concatenate([yd, ys]))):
        err = _posterior_mean(v[f"kernel_{when}"], x, y, world.vertices) - truth
        assert v[f"rmse_{when}"] == pytest.approx(float(np.sqrt(np.mean(err**2))), rel=1e-6)
        assert v[f"mae_{when}"] == pytest.approx(float(np.mean(np.abs(err))), rel=1e-6)
        assert v[f"mae_{when}"] <= v[f"rmse_{when}"] <= np.abs(err).max()
    for when in ("before", "after"):  # the grid's too: an RMSE is at least the MAE, at most the worst error
        assert v[f"grid_mae_{when}"] <= v[f"grid_rmse_{when}"] < 40.0


def test_entropies_are_recomputed_with_the_refitted_kernels_noise(recorded):
    """entropy_before / entropy_after = 0.5 ln|2 pi e (Sigma_VV|data + s2 I)| with numpy, under
    kernel_after (its noise variance s2, not a stand-in), data = pilot / pilot + samples: guards
    the noise term of the joint entropy and any offset on either figure."""
    world, v = recorded["world"], recorded["report"]
    xd, _ = pilot_data(world)
    xs, _ = _samples(recorded)
    k = v["kernel_after"]
    assert k["noise_variance"] > 1e-3  # a noise a stand-in of 1e-6 would be told from
    assert v["entropy_before"] == pytest.approx(_entropy(k, world.vertices, xd), abs=1e-6)
    assert v["entropy_after"] == pytest.approx(_entropy(k, world.vertices, np.concatenate([xd, xs])), abs=1e-6)
    for name, c in v["comparisons"].items():  # each comparison's, given its own kernel and the pilot + its samples
        assert c["entropy_after"] < v["entropy_before"], name


def test_random_comparison_is_its_own_valid_walk_within_the_budget(recorded):
    """The "random" comparison is a walk of the world (checked here on world.json's edge list)
    from start to end, no longer than the budget, other than the shortest path (here [0], the
    loop starting and ending at 0), with one sample per d metres of it: guards against the
    shortest path standing in for the random walk."""
    world, v = recorded["world"], recorded["report"]
    spec = json.loads((Path(world.root) / "world.json").read_text())
    xy = np.asarray(spec["vertices"], dtype=float)
    edges = {frozenset(e) for e in spec["edges"]}
    shortest, rand = v["comparisons"]["shortest"], v["comparisons"]["random"]
    assert shortest["path"] == [LOOP[0]] and shortest["n_samples"] == 1
    walk = rand["path"]
    assert walk != shortest["path"] and len(walk) > 1
    assert walk[0] == LOOP[0] and walk[-1] == LOOP[-1]
    assert all(frozenset((a, b)) in edges for a, b in zip(walk[:-1], walk[1:]))
    cost = float(sum(np.linalg.norm(xy[a] - xy[b]) for a, b in zip(walk[:-1], walk[1:])))
    assert rand["cost"] == pytest.approx(cost, abs=1e-9) and 0 < cost <= BUDGET + 1e-9
    assert rand["n_samples"] == int(np.floor(cost / spec["sample_interval"] + 1e-9)) + 1


def test_realised_mi_is_the_plans_kernels_mi_of_the_recorded_samples_and_the_pilot(recorded):
    """realized_mi = MI(y_V; y_{samples + pilot}) under the plan's kernel (area_one's paper one,
    not the re-fitted kernel_after), with numpy; each comparison walk is sampled at its exact
    positions, so its realised MI is its planned MI."""
    world, v = recorded["world"], recorded["report"]
    xd, _ = pilot_data(world)
    xs, _ = _samples(recorded)
    paper = {"name": "exponential", **json.loads((Path(world.root) / "world.json").read_text())["kernel"]["paper"],
             "jitter": v["kernel_after"]["jitter"]}
    assert v["realized_mi"] == pytest.approx(_mi(paper, world.vertices, np.concatenate([xd, xs])), abs=1e-6)
    assert v["realized_mi"] != pytest.approx(_mi(v["kernel_after"], world.vertices, np.concatenate([xd, xs])), abs=1e-3)
    for name, c in v["comparisons"].items():
        assert c["realized_mi"] == pytest.approx(c["planned_mi"], abs=1e-6), name


def test_grid_errors_are_on_the_free_cells_of_half_a_metre(recorded):
    """grid_rmse / grid_mae: the posterior mean's errors at the centres of the plan's 0.5 m cells
    more than 5 cm from a wall (the floor plan's clearance), before and after."""
    world, v = recorded["world"], recorded["report"]
    fp = world.floorplan
    xmin, xmax, ymin, ymax = fp.extent
    gx, gy = np.meshgrid(np.arange(xmin + 0.25, xmax, 0.5), np.arange(ymin + 0.25, ymax, 0.5))
    pts = np.stack([gx.ravel(), gy.ravel()], axis=1)
    pts = pts[fp.clearance_at(pts) > 0.05]
    assert 0 < len(pts) < gx.size
    truth = RSSField(world).value(pts)
    xd, yd = pilot_data(world)
    xs, ys = _samples(recorded)
    for when, x, y in (("before", xd, yd), ("after", np.concatenate([xd, xs]), np.concatenate([yd, ys]))):
        err = _posterior_mean(v[f"kernel_{when}"], x, y, pts) - truth
        assert v[f"grid_rmse_{when}"] == pytest.approx(float(np.sqrt(np.mean(err**2))), rel=1e-6)
        assert v[f"grid_mae_{when}"] == pytest.approx(float(np.mean(np.abs(err))), rel=1e-6)


def test_comparisons_are_the_seeds_walk_and_noisy_readings_at_every_d(recorded):
    """validate's seed (0) draws, from one Generator, the random walk and then the noisy readings
    (ground truth + N(0, noise_db^2), as a robot's) of the shortest path and of the random walk, at
    every d metres of each: their errors and entropy after, recomputed with numpy, under each
    comparison's own kernel_after, from pilot + those readings."""
    from robot_ipp.planners import Problem
    from robot_ipp.planners.walks import WalkSpace
    from robot_ipp.reward import arc_samples

    world, v = recorded["world"], recorded["report"]
    rng = np.random.default_rng([0, 4])
    walk = WalkSpace(Problem(RewardModel.for_world(world, "paper"), LOOP[0], LOOP[-1], BUDGET)).problem_walk(rng)
    assert v["comparisons"]["random"]["path"] == walk
    field = RSSField(world)
    xd, yd = pilot_data(world)
    truth = field.value(world.vertices)
    for name in ("shortest", "random"):
        c = v["comparisons"][name]
        pos = arc_samples(world.vertices[c["path"]], world.sample_interval)
        ys = field.measure(pos, rng)
        assert len(pos) == c["n_samples"] and np.abs(ys - field.value(pos)).max() > 0
        x, y = np.concatenate([xd, pos]), np.concatenate([yd, ys])
        err = _posterior_mean(c["kernel_after"], x, y, world.vertices) - truth
        assert c["rmse_after"] == pytest.approx(float(np.sqrt(np.mean(err**2))), rel=1e-6), name
        assert c["mae_after"] == pytest.approx(float(np.mean(np.abs(err))), rel=1e-6), name
        assert c["entropy_after"] == pytest.approx(_entropy(c["kernel_after"], world.vertices, x), abs=1e-6), name


# ------------------------------------------------------------------------------ the MCAP log


def test_rss_grid_fields_hold_the_missions_snapshots(recorded):
    """Each /wifi/rss_grid message, decoded by its fields' names and offsets, holds the mission's
    GridSnapshot (best mean in dBm, std >= 0 within the prior's): guards the field layout."""
    grids, seen = recorded["msgs"]["/wifi/rss_grid"], recorded["seen"]["grid"]
    assert len(grids) == len(seen) >= 2  # at the start, every 10 samples, and at the end
    prior_sd = np.sqrt(168.4)  # area_one's paper kernel variance [dB^2]
    for m, (t, g) in zip(grids, seen):
        msg = Grid.FromString(m.data)
        assert m.log_time == round(t * 1e9)
        f = _grid_fields(msg)
        assert set(f) == {"best_mean", "std"} and f["std"].shape == g.shape
        assert np.all(f["std"] >= 0) and np.all(f["std"] <= prior_sd + 1e-3)
        assert np.all((f["best_mean"] > -120) & (f["best_mean"] < -10))
        np.testing.assert_array_equal(f["best_mean"], g.best_mean.astype("<f4"))
        np.testing.assert_array_equal(f["std"], g.std.astype("<f4"))
        assert (msg.pose.position.x, msg.pose.position.y) == pytest.approx(g.origin)
        assert msg.cell_size.x == msg.cell_size.y == pytest.approx(g.cell)


def test_pose_times_step_at_the_pose_rate_and_end_at_the_missions_duration(recorded):
    """read_run's pose_t [s] steps at 1 / state_hz, ends at the mission's duration_s, and agrees
    with the log times and the PoseInFrame stamps decoded here: guards the ns -> s conversion."""
    run, msgs = recorded["run"], recorded["msgs"]["/robot/pose"]
    duration = recorded["seen"]["finish"][0].duration_s
    assert recorded["run"].status["duration_s"] == pytest.approx(duration)
    steps = np.diff(run.pose_t)
    assert np.median(steps) == pytest.approx(1 / STATE_HZ, rel=1e-6)
    assert np.all(steps >= 0) and steps.max() <= 1 / STATE_HZ + 1e-9
    assert run.pose_t[-1] == pytest.approx(duration, abs=1e-6)
    assert run.pose_t[0] == pytest.approx(1 / STATE_HZ, abs=1e-6)
    stamps = []
    for m in msgs:
        p = PoseInFrame.FromString(m.data)
        stamps.append(p.timestamp.seconds + p.timestamp.nanos * 1e-9)
    np.testing.assert_allclose(run.pose_t, stamps, atol=1e-8)
    np.testing.assert_allclose(run.pose_t, [m.log_time * 1e-9 for m in msgs], atol=1e-8)
    assert run.duration_s == pytest.approx(duration, abs=1e-6)


def test_cmd_vel_v_and_omega_are_the_commanded_speeds(recorded):
    """/cmd_vel's v and omega are the follower's (v, omega) handed to the recorder; v, held over
    each pose interval, adds up to the distance driven, and omega's to the heading turned
    between poses: guards the order of the two speeds."""
    cmds = [json.loads(m.data) for m in recorded["msgs"]["/cmd_vel"]]
    seen = recorded["seen"]["state"]
    assert len(cmds) == len(seen) == len(recorded["msgs"]["/robot/pose"])
    v = np.array([c["v"] for c in cmds])
    w = np.array([c["omega"] for c in cmds])
    np.testing.assert_array_equal(v, [s[3][0] for s in seen])
    np.testing.assert_array_equal(w, [s[3][1] for s in seen])
    t = np.array([c["t"] for c in cmds])
    dt = np.diff(t)
    travelled = recorded["seen"]["finish"][0].distance_m
    assert float(np.sum(v[:-1] * dt)) == pytest.approx(travelled, rel=0.1)
    yaw = np.array([s[2] for s in seen])
    turned = (np.diff(yaw) + np.pi) % (2 * np.pi) - np.pi
    assert float(np.sum(w[:-1] * dt)) == pytest.approx(float(np.sum(turned)), abs=0.5)
    assert float(np.sum(np.abs(w[:-1]) * dt)) == pytest.approx(float(np.sum(np.abs(turned))), rel=0.15)
    assert np.all(v >= 0) and v.max() <= 1.0  # the heading follower never reverses; a diffbot's speeds


# ------------------------------------------------------------------------------ validate of runs built here


def _run_of(world, plan: dict, xy: np.ndarray, rss: np.ndarray, world_json: bytes | None = None) -> RunLog:
    """A decoded recording of samples (xy, rss) taken on ``plan``, with no poses."""
    n = len(xy)
    atts = {"plan.json": json.dumps(plan).encode(),
            "world.json": world_json if world_json is not None else (Path(world.root) / "world.json").read_bytes()}
    return RunLog(Path("built.mcap"), {}, atts, {}, 0, 0, np.arange(n, dtype=float), xy, np.arange(n) * world.sample_interval,
                  rss, np.zeros(0), np.zeros((0, 2)), {"status": "completed", "distance_m": 7.5, "duration_s": 40.0})


def test_validate_scores_under_the_plans_kernel_preset_and_walks_from_its_start_to_its_end():
    """A plan 0 -> 4 (7.5 m shortest, budget 12.5 m) under area_one's *fitted* kernel (its default
    is paper), sampled exactly where it plans: realised MI = planned MI; the shortest path is
    0 -> 4, the random walk goes 0 -> 4 within the budget; both sampled at their exact positions."""
    from robot_ipp.reward import arc_samples, world_kernel

    world = load_world("area_one")
    path = [0, 1, 3, 4]
    fitted = RewardModel(world, world_kernel(world, "fitted"))
    plan = {"planner": "brute", "world": "area_one", "start": 0, "end": 4, "budget": 12.5, "path": path,
            "mi": fitted.f(path), "cost": 7.5, "kernel": {"preset": "fitted"}}
    assert abs(plan["mi"] - RewardModel.for_world(world, "paper").f(path)) > 1.0  # the two kernels are told apart
    xy = arc_samples(world.vertices[path], world.sample_interval)
    v = validate_run(_run_of(world, plan, xy, RSSField(world).measure(xy, np.random.default_rng(1))))
    assert v["n_samples"] == 16 and v["distance_m"] == 7.5
    assert v["realized_mi"] == pytest.approx(plan["mi"], abs=1e-6)
    shortest, rand = v["comparisons"]["shortest"], v["comparisons"]["random"]
    assert shortest["path"] == path and shortest["cost"] == pytest.approx(7.5)
    assert rand["path"][0] == 0 and rand["path"][-1] == 4 and rand["cost"] <= 12.5 + 1e-9
    for c in (shortest, rand):
        assert c["realized_mi"] == pytest.approx(c["planned_mi"], abs=1e-6) == fitted.f(c["path"])


def test_validate_refuses_a_recording_of_another_world():
    """The world found by the plan's name must be the one attached: a vertex 1 um off, one vertex
    fewer or no vertex list is refused in one line; 1e-12 m off (a JSON round trip) is the same world."""
    from robot_ipp.errors import UserError
    from robot_ipp.validate import world_of_run

    world = load_world("area_one")
    plan = {"planner": "brute", "world": "area_one", "start": 0, "end": 0, "budget": 10.0, "path": LOOP,
            "mi": 1.0, "cost": 10.0, "kernel": {"preset": "paper"}}
    spec = json.loads((Path(world.root) / "world.json").read_text())

    def run_with(attached: dict) -> RunLog:
        return _run_of(world, plan, world.vertices[:1], np.zeros((1, 10)), json.dumps(attached).encode())

    vertices = np.asarray(spec["vertices"], dtype=float)
    near, off = vertices.copy(), vertices.copy()
    near[5, 1] += 1e-12
    off[5, 1] += 1e-6
    assert world_of_run(run_with({**spec, "vertices": near.tolist()}))[1] == plan
    for attached, message in (({**spec, "vertices": off.tolist()}, "differs from the one attached"),
                              ({**spec, "vertices": vertices[:-1].tolist()}, "differs from the one attached"),
                              ({k: x for k, x in spec.items() if k != "vertices"}, "holds no vertex list")):
        with pytest.raises(UserError, match=message):
            world_of_run(run_with(attached))


def test_summary_gives_the_realised_mi_against_the_planned_in_percent():
    from robot_ipp.validate import summary_lines

    c = {"realized_mi": 1.0, "entropy_after": 2.0, "rmse_after": 3.0}
    r = {"status": "completed", "reason": "", "n_samples": 21, "distance_m": 10.004, "planned_mi": 8.0, "realized_mi": 7.0,
         "entropy_before": 50.0, "entropy_after": 40.0, "rmse_before": 4.0, "rmse_after": 2.0, "grid_rmse_before": 5.0,
         "grid_rmse_after": 3.0, "comparisons": {"shortest": c}}
    lines = summary_lines(r)
    assert lines[0] == "status completed; 21 samples over 10.00 m"
    assert lines[1] == "MI planned 8.0000 nats, realised 7.0000 nats (-12.5 %)"
    assert summary_lines({**r, "planned_mi": 0.0})[1] == "MI realised 7.0000 nats"  # no percent of nothing
    assert lines[-1] == "same budget, other walks (MI / entropy after / RMSE after): shortest 1.000 / 2.00 / 3.00 dB"
