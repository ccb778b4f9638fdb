"""Drive a planned walk in pybullet and sample the WiFi field every d metres.

``run_mission`` steps the physics at 240 Hz, runs the waypoint follower at ``control_hz``, and
integrates the **ground-truth** distance travelled by the base (the simulator's pose, not the
wheel odometry; odometry is integrated too and reported beside it). Each time that distance
passes a multiple of d, the crossing point is found by linear interpolation between the two
physics steps around it (both the position and the time), and every access point is read from
the synthetic field there: ``RSSField.measure`` (ground truth plus N(0, noise_db^2)), with the
mission's own random Generator. The first sample is taken at the start (distance 0), as the
planner's reward assumes.

Everything observable is handed to a ``MissionSink`` (the MCAP logger implements one), so this
module knows nothing of file formats. Faults end the mission with status "failed" and a reason:
wall contact, no progress (stuck) for ``stuck_s`` seconds, or the mission timeout. A stop
request (Ctrl-C) ends it with status "interrupted". In every case the sink's ``finish`` is called.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from robot_ipp.errors import UserError
from robot_ipp.field import RSSField, pilot_data
from robot_ipp.gp import GPPosterior, Kernel
from robot_ipp.sim.follower import Follower, FollowerParams, wheel_speeds
from robot_ipp.sim.physics import TIME_STEP, Physics, robot_spec
from robot_ipp.sim.records import GridSnapshot, MissionResult, MissionSink, Sample
from robot_ipp.world import World


@dataclass(frozen=True)
class MissionParams:
    robot: str = "diffbot"
    """'diffbot' (shipped URDF) or 'husky' (pybullet_data)."""
    follower: str = "heading"
    """'heading' (turn in place, then drive) or 'pure_pursuit'."""
    follow: FollowerParams = field(default_factory=FollowerParams)
    control_hz: float = 60.0
    """follower and fault checks per simulated second."""
    state_hz: float = 20.0
    """pose / tf / wheel-speed records per simulated second."""
    stuck_s: float = 5.0
    """no progress (moved < ``stuck_move_m`` and turned < ``stuck_turn_rad``) for this long = stuck [s]."""
    stuck_move_m: float = 0.02
    stuck_turn_rad: float = 0.05
    timeout_s: float | None = None
    """None: 2 x (length / max speed) + 3 s per waypoint + 30 s."""
    arrival_slack_m: float = 0.05
    """on arrival, a last sample is taken where the robot stops if the next multiple of d is at most
    this much further: the follower stops within its tolerance of the goal, and the plan's last
    sample lies on the goal itself."""
    grid_every: int = 10
    """a GP map update every this many samples (and one at the start and the end)."""
    grid_cell: float = 0.5
    """GP map cell size [m]."""


class LiveMap:
    """GP posterior over a grid from pilot data plus the samples so far (fixed kernel)."""

    def __init__(self, world: World, kernel: Kernel, cell: float):
        xmin, _, ymin, _ = world.floorplan.extent
        self.points, self.shape = world.floorplan.cell_grid(cell)
        self.origin, self.cell = (xmin, ymin), cell
        self.kernel = kernel
        self.x0, self.y0 = pilot_data(world)

    def snapshot(self, samples: list[Sample]) -> GridSnapshot:
        x, y = self.x0, self.y0
        if samples:
            x = np.concatenate([x, np.array([s.xy for s in samples])])
            y = np.concatenate([y, np.array([s.rss for s in samples])])
        mu, var = GPPosterior.fit(self.kernel, x, y).predict(self.points, full_cov=False)
        return GridSnapshot(self.origin, self.cell, self.shape, mu.max(axis=1).reshape(self.shape),
                            np.sqrt(var).reshape(self.shape), len(samples))


def default_timeout(waypoints: np.ndarray, p: MissionParams) -> float:
    length = float(np.linalg.norm(np.diff(waypoints, axis=0), axis=1).sum()) if len(waypoints) > 1 else 0.0
    return 2.0 * length / p.follow.max_speed + 3.0 * len(waypoints) + 30.0


def run_mission(world: World, waypoints: np.ndarray, field_: RSSField, kernel: Kernel, rng: np.random.Generator,
                params: MissionParams | None = None, sink: MissionSink | None = None,
                stop: Callable[[], bool] | None = None, path: list[int] | None = None,
                progress: Callable[[float, float], None] | None = None) -> MissionResult:
    """Drive through ``waypoints`` (W, 2) [m]; sample every world.sample_interval metres.

    kernel: the GP kernel of the live map (the plan's). progress(t, timeout) is called once per
    simulated second.
    """
    p = params or MissionParams()
    sink = sink or MissionSink()
    wp = np.asarray(waypoints, dtype=np.float64)
    if wp.ndim != 2 or wp.shape[1] != 2 or len(wp) == 0:
        raise UserError("a mission needs at least one (x, y) waypoint")
    d = world.sample_interval
    spec = robot_spec(p.robot)
    timeout = p.timeout_s if p.timeout_s is not None else default_timeout(wp, p)
    heading0 = np.arctan2(*(wp[1] - wp[0])[::-1]) if len(wp) > 1 else 0.0
    follower = Follower(wp, p.follow, p.follower)
    live = LiveMap(world, kernel, p.grid_cell)
    ctrl_every = max(1, int(round(1.0 / (p.control_hz * TIME_STEP))))
    state_every = max(1, int(round(1.0 / (p.state_hz * TIME_STEP))))
    stuck_window = max(1, int(round(p.stuck_s / (ctrl_every * TIME_STEP))))

    wall0 = time.perf_counter()
    samples: list[Sample] = []
    status, reason = "completed", ""
    cmd = (0.0, 0.0)
    wheels = (0.0, 0.0)
    with Physics(world, spec, wp[0], heading0) as phys:
        sink.start(world, wp, list(path) if path is not None else [])
        pos, yaw, quat = phys.pose()
        xy_prev = pos[:2].copy()
        enc_prev = phys.wheel_angles()
        dist = odo = 0.0
        step = 0
        t = 0.0
        history: list[tuple[np.ndarray, float]] = []  # pose at each control step, for the stuck check

        def take(xy, tt, s):
            smp = Sample(len(samples), tt, xy, s, field_.measure(xy[None], rng)[0])
            samples.append(smp)
            sink.sample(smp)
            if smp.index % p.grid_every == 0:
                sink.grid(tt, live.snapshot(samples))

        sink.log(0.0, "INFO", f"mission start: {len(wp)} waypoints, robot {spec.name}, follower {p.follower}, "
                              f"sample every {d:g} m, timeout {timeout:.0f} s")
        sink.grid(0.0, live.snapshot([]))
        take(xy_prev.copy(), 0.0, 0.0)
        while True:
            if step % ctrl_every == 0:
                if stop is not None and stop():
                    status, reason = "interrupted", "stopped by the user"
                    break
                if follower.done:
                    break
                if phys.wall_contact():
                    status, reason = "failed", f"wall contact at ({pos[0]:.2f}, {pos[1]:.2f})"
                    break
                history.append((pos[:2].copy(), yaw))
                if len(history) > stuck_window:
                    old_xy, old_yaw = history.pop(0)
                    if (np.linalg.norm(pos[:2] - old_xy) < p.stuck_move_m
                            and abs((yaw - old_yaw + np.pi) % (2 * np.pi) - np.pi) < p.stuck_turn_rad):
                        status, reason = "failed", f"stuck: no progress for {p.stuck_s:g} s at ({pos[0]:.2f}, {pos[1]:.2f})"
                        break
                if t >= timeout:
                    status, reason = "failed", f"timeout after {timeout:.0f} s with waypoint {follower.target} of {len(wp) - 1} next"
                    break
                enc = phys.wheel_angles()  # odometry: mean wheel travel, at the control rate
                odo += spec.wheel_radius * ((enc[0] - enc_prev[0]) + (enc[1] - enc_prev[1])) / 2
                enc_prev = enc
                cmd = follower.command(pos[:2], yaw)
                wheels = wheel_speeds(*cmd, spec.wheel_radius, spec.track)
                phys.drive(*wheels)
            phys.step()
            step += 1
            t_prev, t = t, step * TIME_STEP
            pos, yaw, quat = phys.pose()
            xy = pos[:2].copy()
            heading = np.array([np.cos(yaw), np.sin(yaw)])
            ds = float((xy - xy_prev) @ heading)  # forward travel; sideways jitter and rocking cancel
            while ds > 0 and len(samples) * d <= dist + ds:
                s_k = len(samples) * d
                frac = (s_k - dist) / ds
                take(xy_prev + frac * (xy - xy_prev), t_prev + frac * (t - t_prev), s_k)
            dist += ds
            xy_prev = xy
            if step % state_every == 0:
                sink.state(t, pos, quat, yaw, cmd, wheels, dist)
            if step % int(round(1.0 / TIME_STEP)) == 0:
                sink.tick(t)
                if progress is not None:
                    progress(t, timeout)
        if status == "completed" and len(samples) * d - dist <= p.arrival_slack_m:
            take(pos[:2].copy(), t, dist)
        phys.drive(0.0, 0.0)
        sink.state(t, pos, quat, yaw, (0.0, 0.0), (0.0, 0.0), dist)
    if samples[-1].index % p.grid_every != 0:
        sink.grid(t, live.snapshot(samples))
    reached = len(wp) - 1 if follower.done else follower.target - 1
    result = MissionResult(status, reason, t, dist, abs(odo), samples, reached, len(wp) - 1,
                           time.perf_counter() - wall0, step)
    level = "INFO" if status == "completed" else ("WARN" if status == "interrupted" else "ERROR")
    sink.log(t, level, f"mission {status}" + (f": {reason}" if reason else "") +
             f"; {dist:.2f} m driven, {len(samples)} samples, {t:.1f} s simulated")
    sink.finish(t, result)
    return result
