"""What a mission observes and reports: samples, map snapshots, the result, and the sink
interface they are handed to (no pybullet here, so readers of recordings need no physics)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robot_ipp.world import World


@dataclass(frozen=True)
class Sample:
    index: int
    t: float
    """simulation time [s]."""
    xy: np.ndarray
    """true position [m]: interpolated to the exact multiple of d, or the final pose for the
    arrival sample."""
    distance: float
    """ground-truth distance travelled [m]: index * d, or the whole distance driven for the
    arrival sample (within arrival_slack_m short of index * d)."""
    rss: np.ndarray
    """(k,) noisy readings [dBm], one per access point."""


@dataclass(frozen=True)
class GridSnapshot:
    """The GP posterior on a regular grid: origin (x, y) of the lower-left corner, cell [m]."""

    origin: tuple[float, float]
    cell: float
    shape: tuple[int, int]
    """(rows, cols), rows along y."""
    best_mean: np.ndarray
    """(rows, cols) max over access points of the posterior mean [dBm]."""
    std: np.ndarray
    """(rows, cols) posterior std of the latent field [dB] (shared by all access points)."""
    n_samples: int


@dataclass
class MissionResult:
    status: str
    """'completed', 'failed' or 'interrupted'."""
    reason: str
    duration_s: float
    """simulated time [s]."""
    distance_m: float
    """ground-truth distance travelled [m]."""
    odometry_m: float
    """distance from the wheel encoders [m]."""
    samples: list[Sample]
    waypoints_reached: int
    n_waypoints: int
    wall_s: float
    physics_steps: int

    @property
    def real_time_factor(self) -> float:
        return self.duration_s / max(self.wall_s, 1e-9)


class MissionSink:
    """Receives what the mission observes; the default does nothing (override what you need)."""

    def start(self, world: World, waypoints: np.ndarray, path: list[int]) -> None: ...
    def state(self, t: float, pos: np.ndarray, quat: np.ndarray, yaw: float, cmd: tuple[float, float],
              wheels: tuple[float, float], distance: float) -> None: ...
    def sample(self, s: Sample) -> None: ...
    def grid(self, t: float, g: GridSnapshot) -> None: ...
    def log(self, t: float, level: str, text: str) -> None: ...
    def tick(self, t: float) -> None: ...
    def finish(self, t: float, result: MissionResult) -> None: ...
