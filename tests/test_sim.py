"""The pybullet layer: robot kinematics, followers, sampling, faults, determinism."""

from __future__ import annotations

import numpy as np
import pytest

from robot_ipp.field import RSSField
from robot_ipp.reward import RewardModel, arc_samples
from robot_ipp.sim.follower import Follower, FollowerParams, wheel_speeds
from robot_ipp.sim.mission import MissionParams, run_mission
from robot_ipp.sim.physics import TIME_STEP, Physics, robot_spec
from robot_ipp.sim.records import MissionSink

TOUR20 = [0, 1, 3, 4, 7, 6, 5, 2, 0]  # area_one's optimal 20 m tour (brute force, paper kernel)


@pytest.fixture(scope="module")
def model(area_one):
    return RewardModel.for_world(area_one, "paper")


def test_wheel_speeds_closed_form():
    left, right = wheel_speeds(0.5, 1.0, 0.05, 0.27)
    assert left == pytest.approx((0.5 - 0.135) / 0.05) and right == pytest.approx((0.5 + 0.135) / 0.05)


def test_heading_follower_turns_in_place_then_drives():
    f = Follower(np.array([[0.0, 0.0], [0.0, 2.0]]), FollowerParams())
    v, w = f.command(np.zeros(2), 0.0)  # target straight left: pi/2 of heading error
    assert v == 0.0 and w == pytest.approx(FollowerParams().max_turn_rate)
    v, w = f.command(np.zeros(2), np.pi / 2)
    assert v == pytest.approx(FollowerParams().max_speed) and abs(w) < 1e-9
    v, _ = f.command(np.array([0.0, 1.9]), np.pi / 2)  # slowing down near the waypoint
    assert 0 < v < FollowerParams().max_speed
    f.command(np.array([0.0, 2.0]), np.pi / 2)
    assert f.done


def test_pure_pursuit_curves_towards_the_path():
    f = Follower(np.array([[0.0, 0.0], [5.0, 0.0]]), FollowerParams(), "pure_pursuit")
    v, w = f.command(np.array([0.0, 0.3]), 0.0)  # left of the line, heading along it: turn right
    assert v > 0 and w < 0
    v, w = f.command(np.array([0.0, -0.3]), 0.0)
    assert w > 0


@pytest.mark.parametrize("robot", ["diffbot", "husky"])
def test_commanded_speeds_are_achieved(area_one, robot):
    spec = robot_spec(robot)
    with Physics(area_one, spec, area_one.vertices[0], 0.0) as ph:  # vertex 0 has 2 m free ahead in +x
        p0, y0, _ = ph.pose()
        ph.drive(*wheel_speeds(0.4, 0.0, spec.wheel_radius, spec.track))
        for _ in range(int(0.5 / TIME_STEP)):  # spin up
            ph.step()
        p1, _, _ = ph.pose()
        for _ in range(int(2.0 / TIME_STEP)):
            ph.step()
        p2, _, _ = ph.pose()
        speed = np.linalg.norm(p2[:2] - p1[:2]) / 2.0
        assert speed == pytest.approx(0.4, rel=0.05)
        ph.drive(*wheel_speeds(0.0, 1.0, spec.wheel_radius, spec.track))
        _, ya, _ = ph.pose()
        for _ in range(int(1.0 / TIME_STEP)):
            ph.step()
        _, yb, _ = ph.pose()
        turned = (yb - ya + np.pi) % (2 * np.pi) - np.pi
        assert turned == pytest.approx(1.0, rel=0.1)


@pytest.mark.parametrize("name", ["area_one", "area_two"])
def test_every_wall_box_is_in_the_collision_body(name, request):
    world = request.getfixturevalue(name)
    boxes, _ = world.floorplan.wall_boxes()
    with Physics(world, robot_spec("diffbot"), world.vertices[0], 0.0) as ph:
        assert all(ph.wall_at(((b[0] + b[2]) / 2, (b[1] + b[3]) / 2)) for b in boxes)
        assert not any(ph.wall_at(v) for v in world.vertices)  # and nothing where the robot drives


def test_walls_are_solid(area_one):
    spec = robot_spec("diffbot")
    with Physics(area_one, spec, area_one.vertices[0], np.pi / 2) as ph:  # drive straight into the room's wall
        boxes, _ = area_one.floorplan.wall_boxes()
        ph.drive(*wheel_speeds(0.5, 0.0, spec.wheel_radius, spec.track))
        contact = False
        for _ in range(int(30 / TIME_STEP)):
            ph.step()
            contact = contact or ph.wall_contact()
        p, _, _ = ph.pose()
    inside = [(b[0] <= p[0] <= b[2]) and (b[1] <= p[1] <= b[3]) for b in boxes]
    assert contact and not any(inside)


class Collect(MissionSink):
    def __init__(self):
        self.samples, self.grids, self.logs, self.finished = [], [], [], None

    def sample(self, s):
        self.samples.append(s)

    def grid(self, t, g):
        self.grids.append(g)

    def log(self, t, level, text):
        self.logs.append((level, text))

    def finish(self, t, result):
        self.finished = result


def _mission(world, model, path=TOUR20, seed=0, **params):
    sink = Collect()
    res = run_mission(world, world.vertices[path], RSSField(world), model.kernel, np.random.default_rng(seed),
                      MissionParams(**params), sink, path=path)
    return res, sink


def test_mission_samples_every_d_along_the_plan(area_one, model):
    res, sink = _mission(area_one, model)
    assert res.status == "completed" and sink.finished is res
    d = area_one.sample_interval
    dist = np.array([s.distance for s in res.samples])
    # exact multiples of d (ground truth), except the arrival sample within arrival_slack of the last
    assert np.allclose(dist[:-1], np.arange(len(dist) - 1) * d, atol=1e-9)
    assert 0 < dist[-1] - dist[-2] <= d + 1e-9
    planned = arc_samples(area_one.vertices[TOUR20], d)
    xy = np.array([s.xy for s in res.samples])
    assert len(xy) == len(planned)
    assert np.max(np.linalg.norm(xy - planned, axis=1)) < 0.03  # where the planner put them, to 3 cm
    step = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    assert np.all(step <= d + 1e-6)  # straight-line gap never exceeds the travelled gap
    assert res.distance_m == pytest.approx(20.0, abs=0.05) and res.odometry_m == pytest.approx(20.0, rel=0.02)
    # readings = ground truth at the logged true position + N(0, 1 dB^2)
    field = RSSField(area_one)
    resid = np.array([s.rss for s in res.samples]) - field.value(xy)
    assert abs(resid.mean()) < 0.15 and resid.std() == pytest.approx(1.0, rel=0.1)
    assert len(sink.grids) >= 2 and sink.grids[0].n_samples == 0 and sink.grids[-1].n_samples == len(res.samples)
    assert sink.grids[-1].std.mean() < sink.grids[0].std.mean()  # the map sharpens
    assert res.real_time_factor > 1.0


def test_a_walk_off_the_sample_grid_gets_the_plans_samples_and_the_live_map_is_the_gp(area_two):
    """area_two's 4.5 m edge 14 -> 8 with d = 1 m: the plan samples at 0, 1, .., 4 m, and the robot
    arriving 0.5 m short of the next multiple of d takes no arrival sample (that is only for an
    arrival within arrival_slack_m of one). The live map's last snapshot is the GP given the pilot
    data and the samples: best_mean the highest AP's posterior mean, std the square root of the
    posterior variance, at the grid's points."""
    from robot_ipp.field import pilot_data
    from robot_ipp.gp import GPPosterior

    path = [14, 8]
    model = RewardModel.for_world(area_two, "paper")
    assert area_two.edge_length[(14, 8)] == 4.5 and area_two.sample_interval == 1.0
    res, sink = _mission(area_two, model, path=path)
    assert res.status == "completed" and res.distance_m == pytest.approx(4.5, abs=0.05)
    planned = arc_samples(area_two.vertices[path], 1.0)
    assert len(planned) == 5 == len(res.samples)
    assert np.allclose([s.distance for s in res.samples], np.arange(5.0), atol=1e-9)
    last = sink.grids[-1]
    assert last.n_samples == 5
    points, shape = area_two.floorplan.cell_grid(MissionParams().grid_cell)
    x0, y0 = pilot_data(area_two)
    x = np.concatenate([x0, [s.xy for s in res.samples]])
    y = np.concatenate([y0, [s.rss for s in res.samples]])
    mu, var = GPPosterior.fit(model.kernel, x, y).predict(points, full_cov=False)
    assert last.shape == shape and mu.shape[1] == len(area_two.access_points) > 1
    assert np.allclose(last.best_mean, mu.max(axis=1).reshape(shape), atol=1e-9)
    assert np.allclose(last.std, np.sqrt(var).reshape(shape), atol=1e-9)


def test_a_world_in_utm_coordinates_plans_and_drives_as_at_home(area_one, model, tmp_path):
    """area_one moved 512 km east and 5012 km north (UTM-sized coordinates): the same walk has the
    same MI, and the robot drives it as at home to the millimetre, since pybullet's origin moves
    with the plan. With pybullet at the world's origin (its single precision in 0.5 m steps there)
    the robot never reached its first waypoint and timed out (measured)."""
    import json
    import shutil

    from robot_ipp.world import load_world

    shift = np.array([512345.678, 5012345.678])
    shutil.copytree(area_one.root, tmp_path / "utm")
    spec = json.loads((tmp_path / "utm" / "world.json").read_text())
    spec["floorplan"]["origin"] = (np.array(spec["floorplan"]["origin"]) + shift).tolist()
    for key in ("vertices", "access_points", "pilot"):
        spec[key] = (np.array(spec[key]) + shift).tolist()
    (tmp_path / "utm" / "world.json").write_text(json.dumps(spec))
    far = load_world(tmp_path / "utm")
    far_model = RewardModel.for_world(far, "paper")
    assert far_model.f(TOUR20) == pytest.approx(model.f(TOUR20), rel=1e-9)
    home, _ = _mission(area_one, model)
    away, _ = _mission(far, far_model)
    assert home.status == away.status == "completed" and len(away.samples) == len(home.samples)
    xy_home = np.array([s.xy for s in home.samples])
    xy_away = np.array([s.xy for s in away.samples]) - shift
    assert np.max(np.linalg.norm(xy_away - xy_home, axis=1)) < 0.005
    assert away.distance_m == pytest.approx(home.distance_m, abs=1e-3)


def test_mission_is_deterministic_for_a_seed(area_one, model):
    a, _ = _mission(area_one, model, path=[0, 1, 3], seed=4)
    b, _ = _mission(area_one, model, path=[0, 1, 3], seed=4)
    c, _ = _mission(area_one, model, path=[0, 1, 3], seed=5)
    assert [s.rss.tolist() for s in a.samples] == [s.rss.tolist() for s in b.samples]
    assert [s.xy.tolist() for s in a.samples] == [s.xy.tolist() for s in b.samples]
    assert [s.rss.tolist() for s in a.samples] != [s.rss.tolist() for s in c.samples]


def test_wall_contact_fails_the_mission(area_one, model):
    # vertex 0 (2, 0) -> a point beyond the wall at y = -1.2 south of it: straight into the wall
    world = area_one
    wp = np.array([world.vertices[0], world.vertices[0] + [0.0, -3.0]])
    sink = Collect()
    res = run_mission(world, wp, RSSField(world), model.kernel, np.random.default_rng(0), MissionParams(), sink)
    assert res.status == "failed" and res.reason.startswith("wall contact")
    assert sink.finished is res and sink.logs[-1][0] == "ERROR"


def test_stuck_and_timeout_are_reported(area_one, model):
    res, _ = _mission(area_one, model, follow=FollowerParams(max_speed=1e-4, min_speed=1e-4), stuck_s=2.0)
    assert res.status == "failed" and res.reason.startswith("stuck")
    assert res.duration_s == pytest.approx(2.0, abs=0.2)
    res, _ = _mission(area_one, model, timeout_s=3.0)
    assert res.status == "failed" and res.reason.startswith("timeout") and res.duration_s == pytest.approx(3.0, abs=0.05)


def test_stop_request_interrupts(area_one, model):
    calls = {"n": 0}

    def stop():
        calls["n"] += 1
        return calls["n"] > 120  # after 2 simulated seconds

    res = run_mission(area_one, area_one.vertices[TOUR20], RSSField(area_one), model.kernel, np.random.default_rng(0),
                      MissionParams(), Collect(), stop=stop)
    assert res.status == "interrupted" and res.duration_s == pytest.approx(2.0, abs=0.05)


def test_pure_pursuit_completes_and_cuts_corners(area_one, model):
    """It cuts the tour's corners but keeps to its edges elsewhere: every sample within 0.11 m of
    the planned polyline, 0.02 m on average (0.098 and 0.015 m here; aiming along the line to
    the next waypoint instead of at the edge, it was 0.140 and 0.025 m)."""
    res, _ = _mission(area_one, model, follower="pure_pursuit")
    assert res.status == "completed"
    assert res.distance_m < 19.5  # corners cut (the heading follower drives 20.0 m to within 5 cm)
    a, b = area_one.vertices[TOUR20[:-1]], area_one.vertices[TOUR20[1:]]
    xy = np.array([s.xy for s in res.samples])
    t = np.clip(np.einsum("skj,kj->sk", xy[:, None] - a, b - a) / np.einsum("kj,kj->k", b - a, b - a), 0, 1)
    off = np.linalg.norm(a + t[..., None] * (b - a) - xy[:, None], axis=-1).min(axis=1)
    assert off.max() < 0.11 and off.mean() < 0.02, (off.max(), off.mean())


def test_unknown_robot_and_follower_are_one_line_errors(area_one, model):
    from robot_ipp.errors import UserError

    with pytest.raises(UserError, match="unknown robot"):
        _mission(area_one, model, robot="rover")
    with pytest.raises(UserError, match="unknown follower"):
        _mission(area_one, model, follower="lqr")


# ------------------------------------------------------------------ followers: closed-form commands


def test_heading_follower_corrects_in_proportion_and_aligns_within_align_rad():
    """Heading error e = bearing of the waypoint - yaw: within align_rad it drives at full speed
    (2 m out) with omega = heading_gain * e; beyond it turns in place at that rate; the error is
    wrapped to (-pi, pi], so a waypoint 0.28 rad to the left across the +-pi seam is a left turn."""
    p = FollowerParams()
    f = Follower(np.array([[0.0, 0.0], [0.0, 2.0]]), p)
    for e in (0.03, -0.03, 0.049):
        v, w = f.command(np.zeros(2), np.pi / 2 - e)
        assert v == pytest.approx(p.max_speed) and w == pytest.approx(p.heading_gain * e)
    for e in (0.051, 0.07, -0.2):
        v, w = f.command(np.zeros(2), np.pi / 2 - e)
        assert v == 0.0 and w == pytest.approx(p.heading_gain * e)
    seam = Follower(np.array([[0.0, 0.0], [2 * np.cos(-3.0), 2 * np.sin(-3.0)]]), p)
    v, w = seam.command(np.zeros(2), 3.0)  # bearing -3.0 rad, yaw 3.0 rad: e = 2 pi - 6 = 0.283
    assert v == 0.0 and w == pytest.approx(p.heading_gain * (2 * np.pi - 6.0))


def test_heading_follower_slows_linearly_over_slow_radius_to_min_speed_within_max_speed():
    p = FollowerParams()
    f = Follower(np.array([[0.0, 0.0], [0.0, 2.0]]), p)
    for dist in (0.4, 0.1, 0.05):
        v, _ = f.command(np.array([0.0, 2.0 - dist]), np.pi / 2)
        assert v == pytest.approx(p.max_speed * dist / p.slow_radius)
    v, _ = f.command(np.array([0.0, 1.99]), np.pi / 2)
    assert v == pytest.approx(p.min_speed)  # 0.01 m out: the floor
    slow = Follower(np.array([[0.0, 0.0], [0.0, 2.0]]), FollowerParams(max_speed=0.01))  # below min_speed
    assert slow.command(np.array([0.0, 1.9]), np.pi / 2)[0] == pytest.approx(0.01)
    assert slow.command(np.zeros(2), np.pi / 2)[0] == pytest.approx(0.01)


def test_heading_follower_reaches_intermediate_waypoints_only_within_tolerance():
    """The heading follower keeps to the planned edges: a corner 0.3 m ahead (inside the look-ahead)
    stays the target until the robot is within tolerance of it; pure pursuit passes it at once."""
    wp = np.array([[0.0, 0.0], [0.3, 0.0], [0.3, 2.0]])
    f = Follower(wp, FollowerParams())
    v, w = f.command(np.zeros(2), 0.0)
    assert f.target == 1 and v == pytest.approx(0.5 * 0.3 / 0.5) and w == 0.0
    f.command(np.array([0.299, 0.0]), 0.0)
    assert f.target == 2 and not f.done
    pp = Follower(wp, FollowerParams(), "pure_pursuit")
    pp.command(np.zeros(2), 0.0)
    assert pp.target == 2


def test_pure_pursuit_curvature_is_two_sin_alpha_over_the_lookahead():
    """Robot at the origin heading +x, next waypoint (2, 1) (not the last): the look-ahead point is
    L = 0.4 m towards it, alpha = atan2(1, 2), omega = v * 2 sin(alpha) / L at full speed (1.118 <
    1.5 rad/s).
    Towards (1, +-1) (alpha = pi/4) 2 v sin(alpha) / L = 1.77 rad/s is over the limit: omega is the
    limit and v drops to keep the curvature."""
    p = FollowerParams()
    f = Follower(np.array([[0.0, 0.0], [2.0, 1.0], [4.0, 1.0]]), p, "pure_pursuit")
    v, w = f.command(np.zeros(2), 0.0)
    assert v == pytest.approx(p.max_speed) and w == pytest.approx(p.max_speed * 2 * np.sin(np.arctan2(1, 2)) / p.lookahead)
    for side in (1.0, -1.0):
        f = Follower(np.array([[0.0, 0.0], [1.0, side], [2.0, side]]), p, "pure_pursuit")
        v, w = f.command(np.zeros(2), 0.0)
        kappa = 2 * np.sin(np.pi / 4) / p.lookahead
        assert w == pytest.approx(side * p.max_turn_rate) and v == pytest.approx(p.max_turn_rate / kappa)


def test_pure_pursuit_turns_in_place_only_for_a_target_behind_and_towards_it():
    p = FollowerParams()
    for deg, side in ((100.0, 1.0), (-100.0, -1.0), (170.0, 1.0)):
        a = np.radians(deg)
        f = Follower(np.array([[0.0, 0.0], [2 * np.cos(a), 2 * np.sin(a)]]), p, "pure_pursuit")
        v, w = f.command(np.zeros(2), 0.0)
        assert v == 0.0 and w == pytest.approx(side * min(p.max_turn_rate, p.heading_gain * abs(a)))
    a = np.radians(60.0)  # ahead (|alpha| < pi/2): it drives on the arc, at the turn-rate limit
    f = Follower(np.array([[0.0, 0.0], [2 * np.cos(a), 2 * np.sin(a)]]), p, "pure_pursuit")
    v, w = f.command(np.zeros(2), 0.0)
    assert w == pytest.approx(p.max_turn_rate) and v == pytest.approx(p.max_turn_rate * p.lookahead / (2 * np.sin(a)))


def test_pure_pursuit_slows_towards_its_last_waypoint_and_stops_within_tolerance():
    """The last waypoint is reached within tolerance (not within the look-ahead, as the others):
    0.2 m out the robot still drives, at max_speed * 0.2 / slow_radius straight at it."""
    p = FollowerParams()
    f = Follower(np.array([[0.0, 0.0], [0.2, 0.0]]), p, "pure_pursuit")
    v, w = f.command(np.zeros(2), 0.0)
    assert not f.done and v == pytest.approx(p.max_speed * 0.2 / p.slow_radius) and w == pytest.approx(0.0)
    assert f.command(np.array([0.19, 0.0]), 0.0)[0] == pytest.approx(p.min_speed)
    assert f.command(np.array([0.199, 0.0]), 0.0) == (0.0, 0.0) and f.done


def test_the_robot_starts_where_and_facing_as_asked(area_one):
    """After settling, the base link frame is at the start (x, y) on the floor, at the requested yaw."""
    spec = robot_spec("diffbot")
    for yaw in (np.pi / 2, -2.0, 3.0):
        with Physics(area_one, spec, area_one.vertices[5], yaw) as ph:
            p, y, _ = ph.pose()
        assert np.allclose(p[:2], area_one.vertices[5], atol=2e-3) and p[2] == pytest.approx(spec.spawn_z, abs=5e-3)
        assert abs((y - yaw + np.pi) % (2 * np.pi) - np.pi) < 5e-3


def test_pure_pursuit_aims_at_the_planned_edge_not_at_the_waypoint():
    """A robot 0.3 m beside the edge (0, 0) -> (5, 0) aims at the edge's point 0.4 m from it,
    (1 + sqrt(0.4^2 - 0.3^2), 0), and so rejoins the edge (a look-ahead point on the line to the
    waypoint would leave it parallel to the edge for metres); 1 m beside it, out of the look-ahead,
    it aims 0.4 m towards the waypoint, so it turns on an arc of the look-ahead's scale (an arc
    through the waypoint itself would swing metres wide)."""
    p = FollowerParams()
    f = Follower(np.array([[0.0, 0.0], [5.0, 0.0], [5.0, 5.0]]), p, "pure_pursuit")
    ahead = np.sqrt(0.4**2 - 0.3**2)
    assert f._lookahead_point(np.array([1.0, 0.3])) == pytest.approx([1.0 + ahead, 0.0])
    v, w = f.command(np.array([1.0, 0.3]), 0.0)
    alpha = np.arctan2(-0.3, ahead)
    assert w == pytest.approx(-p.max_turn_rate) and v == pytest.approx(p.max_turn_rate * p.lookahead / (2 * abs(np.sin(alpha))))
    towards = np.array([4.0, -1.0]) / np.sqrt(17.0)
    assert f._lookahead_point(np.array([1.0, 1.0])) == pytest.approx(np.array([1.0, 1.0]) + 0.4 * towards)
    v, w = f.command(np.array([1.0, 1.0]), 0.0)
    kappa = 2 * np.sin(np.arctan2(-1.0, 4.0)) / p.lookahead
    assert w == pytest.approx(v * kappa) and v == pytest.approx(p.max_speed)
    f.command(np.array([4.8, 0.1]), 0.0)  # the corner inside the look-ahead: on along the next edge
    assert f.target == 2 and f._lookahead_point(np.array([4.8, 0.1])) == pytest.approx(
        [5.0, 0.1 + np.sqrt(0.4**2 - 0.2**2)])


def test_pure_pursuit_drives_the_last_edge_at_full_speed_until_slow_radius_from_its_end():
    """Slowing is over the last slow_radius metres to the end of the walk: on a 5 m last edge the
    robot drives at max_speed (the distance to the look-ahead point, at most 0.4 m, is no measure
    of that), 0.3 m from the end at max_speed * 0.3 / slow_radius."""
    p = FollowerParams()
    for wp in ([[0.0, 0.0], [5.0, 0.0]], [[-1.0, 0.0], [0.0, 0.0], [5.0, 0.0]]):
        f = Follower(np.array(wp), p, "pure_pursuit")
        f.command(np.array([-0.3, 0.0]), 0.0)  # (the corner at the origin is inside the look-ahead: passed)
        assert f.target == len(wp) - 1
        assert f.command(np.array([0.5, 0.0]), 0.0) == pytest.approx((p.max_speed, 0.0))
        assert f.command(np.array([4.7, 0.0]), 0.0) == pytest.approx((p.max_speed * 0.3 / p.slow_radius, 0.0))


class Steps(Collect):
    """Collect, plus every state record (one per physics step at state_hz = 240) and tick."""

    def __init__(self):
        super().__init__()
        self.states, self.ticks = [], []

    def state(self, t, pos, quat, yaw, cmd, wheels, distance):
        self.states.append((t, np.array(pos[:2]), yaw, cmd, distance))

    def tick(self, t):
        self.ticks.append(t)


def test_each_sample_interpolates_the_two_physics_steps_around_its_multiple_of_d(area_one, model):
    """Path 0 -> 2 -> 3 (north 2.5 m, then east 2.5 m), a state record at every physics step: the
    distance grows by each step's forward component (displacement . (cos yaw, sin yaw), so it
    shrinks where the base rocks back); sample k (k * d) is the linear interpolation, in position
    and time, between the two steps whose distances bracket k * d; the arrival sample is the
    final pose, at the true distance. The robot starts facing the first edge (it drives at once);
    the live map is drawn at the start, at samples 0, 10, 20, .. and at the end; progress and
    tick come once per simulated second, with the default timeout 2 x 5 m / 0.5 m/s + 3 s x 3
    waypoints + 30 s = 59 s."""
    path = [0, 2, 3]
    sink, calls = Steps(), []
    res = run_mission(area_one, area_one.vertices[path], RSSField(area_one), model.kernel, np.random.default_rng(0),
                      MissionParams(state_hz=240.0), sink, path=path, progress=lambda t, timeout: calls.append((t, timeout)))
    d = area_one.sample_interval
    assert res.status == "completed" and (res.waypoints_reached, res.n_waypoints) == (2, 2)
    assert len(sink.states) == res.physics_steps + 1 and sink.states[-1][3] == (0.0, 0.0)  # + the stop record
    steps = sink.states[:-1]
    t = np.array([0.0] + [s[0] for s in steps])
    xy = np.array([res.samples[0].xy] + [s[1] for s in steps])
    yaw = np.array([s[2] for s in steps])
    dist = np.array([0.0] + [s[4] for s in steps])
    np.testing.assert_allclose(t, np.arange(len(t)) * TIME_STEP, atol=1e-9)
    assert abs(yaw[0] - np.pi / 2) < 0.01 and steps[0][3][0] > 0  # facing north, driving
    forward = np.einsum("ij,ij->i", np.diff(xy, axis=0), np.stack([np.cos(yaw), np.sin(yaw)], axis=1))
    np.testing.assert_allclose(np.diff(dist), forward, atol=1e-12)
    assert forward.min() < 0  # the base rocks back now and then: no absolute value
    inner = res.samples[1:-1]
    assert len(inner) == 9 and [s.index for s in res.samples] == list(range(11))
    for s in inner:
        assert s.distance == pytest.approx(s.index * d, abs=1e-12)
        i = int(np.argmax(dist >= s.distance))
        f = (s.distance - dist[i - 1]) / (dist[i] - dist[i - 1])
        np.testing.assert_allclose(s.xy, xy[i - 1] + f * (xy[i] - xy[i - 1]), atol=1e-12)
        assert s.t == pytest.approx(t[i - 1] + f * (t[i] - t[i - 1]), abs=1e-12)
    last = res.samples[-1]
    assert last.distance == res.distance_m == dist[-1] and last.t == res.duration_s == t[-1]
    np.testing.assert_array_equal(last.xy, xy[-1])
    assert [g.n_samples for g in sink.grids] == [0, 1, 11]
    assert [g.origin for g in sink.grids] == [tuple(area_one.floorplan.extent[::2])] * 3
    assert sink.ticks == [float(k) for k in range(1, int(res.duration_s) + 1)]
    assert calls == [(k, 59.0) for k in sink.ticks]


def test_default_timeout_is_twice_the_driving_time_plus_3_s_a_waypoint_plus_30_s():
    from robot_ipp.sim.mission import default_timeout

    wp = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 4.0], [0.0, 0.0]])  # 3 + 4 + 5 = 12 m
    assert default_timeout(wp, MissionParams()) == pytest.approx(2 * 12 / 0.5 + 3 * 4 + 30)
    assert default_timeout(wp, MissionParams(follow=FollowerParams(max_speed=2.0))) == pytest.approx(2 * 12 / 2 + 12 + 30)
    assert default_timeout(wp[:1], MissionParams()) == pytest.approx(3 + 30)


def test_a_mission_needs_a_waypoint(area_one, model):
    from robot_ipp.errors import UserError

    for wp in (np.zeros((0, 2)), np.zeros(2), np.zeros((2, 3))):
        with pytest.raises(UserError, match="at least one"):
            run_mission(area_one, wp, RSSField(area_one), model.kernel, np.random.default_rng(0))


def test_a_stopped_mission_takes_no_arrival_sample_counts_the_waypoints_passed_and_warns(area_one, model):
    """Stopped 0.47 m out (within arrival_slack_m of the next multiple of d): no arrival sample,
    that is for a completed mission; stopped 6 m along the tour (2.5 m edges), two waypoints are
    behind it. The last log line is a warning; the last state record commands (0, 0)."""
    for stop_at, n_samples, reached in ((0.47, 1, 0), (6.0, 13, 2)):
        sink = Steps()
        res = run_mission(area_one, area_one.vertices[TOUR20], RSSField(area_one), model.kernel,
                          np.random.default_rng(0), MissionParams(state_hz=240.0), sink,
                          stop=lambda sink=sink, at=stop_at: bool(sink.states) and sink.states[-1][4] >= at)
        assert res.status == "interrupted" and stop_at <= res.distance_m < stop_at + 0.02
        assert [s.distance for s in res.samples] == pytest.approx(np.arange(n_samples) * 0.5, abs=1e-12)
        assert (res.waypoints_reached, res.n_waypoints) == (reached, 8)
        assert sink.logs[-1][0] == "WARN"
        assert sink.states[-2][3][0] > 0 and sink.states[-1][3] == (0.0, 0.0)  # driving, then the stop record


def test_stuck_and_timeout_end_the_mission_at_the_control_step_they_are_due(area_one, model):
    """A robot that never moves is stuck after exactly stuck_s (the first control step with a pose
    stuck_s old to compare with); the timeout ends it at exactly timeout_s."""
    res, _ = _mission(area_one, model, follow=FollowerParams(max_speed=1e-4, min_speed=1e-4), stuck_s=2.0)
    assert res.reason.startswith("stuck") and res.duration_s == pytest.approx(2.0, abs=1e-9)
    res, _ = _mission(area_one, model, timeout_s=3.0)
    assert res.reason.startswith("timeout") and res.duration_s == pytest.approx(3.0, abs=1e-9)


def test_a_robot_that_stops_after_driving_is_stuck_and_one_turning_in_place_is_not(area_one, model, monkeypatch):
    """Stuck is no progress over the last stuck_s, not since the start: a follower that commands
    (0, 0) after driving 2 s east (0.99 m), or 1.5 s west (where the yaw at rest flickers between
    +pi and -pi: the turn is wrapped; unwrapped, it was stuck 0.5 s late), fails stuck stuck_s later. A slow U-turn in place
    (0.3 rad/s, 10 s for pi) is progress: that mission completes with stuck_s = 2 s."""
    import robot_ipp.sim.mission as mission_mod

    res, _ = _mission(area_one, model, path=[0, 1, 0], follow=FollowerParams(max_turn_rate=0.3), stuck_s=2.0)
    assert res.status == "completed" and res.duration_s > 15.0

    for path, calls in ((TOUR20, 120), ([1, 0], 90)):  # control steps at 60 Hz

        class Stalls(Follower):
            n = 0

            def command(self, xy, yaw, calls=calls):
                type(self).n += 1
                return super().command(xy, yaw) if type(self).n <= calls else (0.0, 0.0)

        monkeypatch.setattr(mission_mod, "Follower", Stalls)
        res, _ = _mission(area_one, model, path=path, stuck_s=2.0)
        assert res.reason.startswith("stuck") and res.distance_m > 0.4
        assert abs(res.duration_s - (calls / 60 + 2.0)) < 0.1, (path, res.duration_s)  # it stops at once


def test_real_time_factor_is_simulated_over_wall_time():
    from robot_ipp.sim.records import MissionResult

    def result(duration, wall):
        return MissionResult("completed", "", duration, 1.0, 1.0, [], 1, 1, wall, 10)

    assert result(30.0, 0.5).real_time_factor == pytest.approx(60.0)
    assert result(30.0, 2.0).real_time_factor == pytest.approx(15.0)
    assert result(3.0, 0.0).real_time_factor == pytest.approx(3e9)  # no division by zero


def test_the_arrival_sample_is_taken_only_within_arrival_slack_of_the_next_multiple_of_d(area_one, model):
    """d = 0.5 m, arrival_slack_m = 0.05 m: a 0.97 m walk ends 0.03 m short of 1.0 m and gets an
    arrival sample there (at its true distance); a 0.93 m walk, 0.07 m short, gets none."""
    for length, arrival in ((0.97, True), (0.93, False)):
        wp = np.array([area_one.vertices[0], area_one.vertices[0] + [0.0, length]])
        res = run_mission(area_one, wp, RSSField(area_one), model.kernel, np.random.default_rng(0))
        assert res.status == "completed" and res.distance_m == pytest.approx(length, abs=0.005)
        dist = [s.distance for s in res.samples]
        assert dist == pytest.approx([0.0, 0.5] + ([res.distance_m] if arrival else []), abs=1e-12)


def test_a_one_waypoint_mission_or_an_immediate_stop_ends_at_the_first_control_step(area_one, model):
    """A walk of one vertex (a plan [v]) is done before the first physics step: completed at t = 0
    with its one sample at the start; a stop requested at once interrupts at t = 0 as well."""
    for wp, stop, status in ((area_one.vertices[[5]], None, "completed"), (area_one.vertices[TOUR20], lambda: True, "interrupted")):
        res = run_mission(area_one, wp, RSSField(area_one), model.kernel, np.random.default_rng(0), stop=stop)
        assert (res.status, res.physics_steps, res.duration_s, res.distance_m) == (status, 0, 0.0, 0.0)
        assert len(res.samples) == 1 and res.samples[0].distance == 0.0 and res.waypoints_reached == 0


def test_the_live_maps_cell_r_c_is_the_gp_at_its_centre_from_the_plans_lower_left_corner(area_two):
    """area_two's plan spans x -4 .. 68 m, y -2 .. 31 m: a snapshot's origin is (-4, -2), and its
    cell (r, c), rows along y, holds the GP (pilot data only) at origin + ((c + 1/2), (r + 1/2)) x cell."""
    from robot_ipp.field import pilot_data
    from robot_ipp.gp import GPPosterior
    from robot_ipp.sim.mission import LiveMap

    kernel = RewardModel.for_world(area_two, "paper").kernel
    g = LiveMap(area_two, kernel, 0.5).snapshot([])
    assert g.origin == (-4.0, -2.0) and g.cell == 0.5 and g.shape == (66, 144) and g.n_samples == 0
    rc = np.array([[0, 0], [65, 0], [0, 143], [30, 77]])
    centres = np.array([-4.0, -2.0]) + (rc[:, ::-1] + 0.5) * 0.5
    mu, var = GPPosterior.fit(kernel, *pilot_data(area_two)).predict(centres, full_cov=False)
    np.testing.assert_allclose(g.best_mean[rc[:, 0], rc[:, 1]], mu.max(axis=1), atol=1e-9)
    np.testing.assert_allclose(g.std[rc[:, 0], rc[:, 1]], np.sqrt(var), atol=1e-9)
