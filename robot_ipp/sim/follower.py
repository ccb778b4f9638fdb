"""Waypoint followers for a differential-drive robot: pure functions of the pose, no physics.

Both return a body-frame command (v [m/s], omega [rad/s]) within the speed and turn-rate limits,
and say when the current waypoint counts as reached (within ``tolerance`` metres).

- ``heading`` (default): turn in place until the heading error is below ``align_rad``, then
  drive with proportional heading correction, slowing down over the last ``slow_radius`` metres.
  The trajectory stays on the planned edges, so samples fall where the planner put them.
- ``pure_pursuit``: track the point of the planned polyline ``lookahead`` metres from the robot,
  farthest along the edge being driven (curvature 2 sin(alpha) / L, Coulter 1992), slowing over the
  last ``slow_radius`` metres to the end. Smoother and faster at corners, but it cuts them, so the
  samples drift off the planned edges (by up to half the look-ahead where a walk turns back).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robot_ipp.errors import UserError

FOLLOWERS = ("heading", "pure_pursuit")


@dataclass(frozen=True)
class FollowerParams:
    max_speed: float = 0.5
    """[m/s]"""
    max_turn_rate: float = 1.5
    """[rad/s]"""
    tolerance: float = 0.002
    """a waypoint is reached within this distance [m]."""
    align_rad: float = 0.05
    """heading error below which the heading follower drives forward [rad]."""
    heading_gain: float = 4.0
    """omega per radian of heading error [1/s]."""
    slow_radius: float = 0.5
    """distance over which a follower slows: the heading follower towards each waypoint, pure pursuit towards the end [m]."""
    min_speed: float = 0.03
    """speed floor while approaching [m/s] (so the last centimetres do not take forever)."""
    lookahead: float = 0.4
    """pure pursuit look-ahead distance [m]."""



def wrap(a: float) -> float:
    return float((a + np.pi) % (2 * np.pi) - np.pi)


class Follower:
    """Follows waypoints (W, 2) [m] in order; ``command`` gives (v, omega, index of target)."""

    def __init__(self, waypoints: np.ndarray, params: FollowerParams, kind: str = "heading"):
        if kind not in FOLLOWERS:
            raise UserError(f"unknown follower '{kind}'; use {' or '.join(FOLLOWERS)}")
        self.wp = np.asarray(waypoints, dtype=np.float64)
        self.p = params
        self.kind = kind
        self.target = 1 if len(self.wp) > 1 else 0
        self.done = len(self.wp) <= 1

    def command(self, xy: np.ndarray, yaw: float) -> tuple[float, float]:
        """Command for the current pose; advances past reached waypoints."""
        while not self.done and np.linalg.norm(self.wp[self.target] - xy) <= self._radius():
            self.target += 1
            self.done = self.target >= len(self.wp)
        if self.done:
            return 0.0, 0.0
        if self.kind == "heading":
            return self._heading(xy, yaw)
        return self._pursuit(xy, yaw)

    def _radius(self) -> float:
        last = self.target == len(self.wp) - 1
        # pure pursuit passes intermediate waypoints once they are inside the look-ahead circle
        return self.p.tolerance if self.kind == "heading" or last else max(self.p.lookahead, self.p.tolerance)

    def _limit(self, v: float, w: float) -> tuple[float, float]:
        return float(np.clip(v, 0.0, self.p.max_speed)), float(np.clip(w, -self.p.max_turn_rate, self.p.max_turn_rate))

    def _heading(self, xy, yaw):
        d = self.wp[self.target] - xy
        dist = float(np.hypot(*d))
        err = wrap(np.arctan2(d[1], d[0]) - yaw)
        w = self.p.heading_gain * err
        if abs(err) > self.p.align_rad and dist > self.p.tolerance:
            return self._limit(0.0, w)  # turn in place
        v = max(self.p.min_speed, self.p.max_speed * min(1.0, dist / self.p.slow_radius))
        return self._limit(v, w)

    def _pursuit(self, xy, yaw):
        goal = self._lookahead_point(xy)
        d = goal - xy
        dist = float(np.hypot(*d))
        alpha = wrap(np.arctan2(d[1], d[0]) - yaw)
        if abs(alpha) > np.pi / 2:  # target behind: turn towards it first
            return self._limit(0.0, self.p.heading_gain * alpha)
        last = self.target == len(self.wp) - 1
        v = self.p.max_speed
        if last:  # slowing over the last slow_radius metres to the end (the look-ahead point is at most L away)
            to_end = float(np.hypot(*(self.wp[-1] - xy)))
            v = max(self.p.min_speed, v * min(1.0, to_end / self.p.slow_radius))
        kappa = 2.0 * np.sin(alpha) / max(dist, 1e-6)
        w = v * kappa
        if abs(w) > self.p.max_turn_rate:  # keep the curvature, slow down
            v *= self.p.max_turn_rate / abs(w)
            w = np.sign(w) * self.p.max_turn_rate
        return self._limit(v, w)

    def _lookahead_point(self, xy):
        """The point of the planned polyline at distance ``lookahead`` from xy, farthest along the
        edge being driven (waypoint target - 1 to target) or, where that edge ends inside the circle,
        a later one; the polyline's end once it is within the look-ahead. Where the circle meets
        no point of the edge ahead (a robot pushed more than the look-ahead off it, or behind its
        start), the point ``lookahead`` towards the edge's end: the robot turns towards it on a
        tight arc, not a wide one through the waypoint, and takes the edge again as it nears it."""
        L = self.p.lookahead
        for i in range(self.target, len(self.wp)):
            a, b = self.wp[i - 1], self.wp[i]
            if np.linalg.norm(b - xy) >= L:
                # solve |a + t (b - a) - xy| = L for the largest t in [0, 1]
                f, dv = a - xy, b - a
                qa, qb, qc = dv @ dv, 2 * f @ dv, f @ f - L * L
                disc = qb * qb - 4 * qa * qc
                if qa > 0 and disc >= 0:
                    t = (-qb + np.sqrt(disc)) / (2 * qa)
                    if 0.0 <= t <= 1.0:
                        return a + t * dv
                return xy + L * (b - xy) / np.linalg.norm(b - xy)
            if i == len(self.wp) - 1:
                return b
        return self.wp[-1]


def wheel_speeds(v: float, w: float, radius: float, track: float) -> tuple[float, float]:
    """Body command -> (left, right) wheel angular speed [rad/s]."""
    return (v - w * track / 2) / radius, (v + w * track / 2) / radius
