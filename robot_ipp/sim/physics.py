"""Headless pybullet world: floor, the floor plan's walls, a differential-drive robot.

The only module that imports pybullet. Each ``Physics`` owns its own DIRECT client, so several
can run in one process (tests, benchmarks) without sharing state.

- Fixed 240 Hz steps (``TIME_STEP``), gravity -9.81 m/s^2, no real-time sleeping.
- Local coordinates: pybullet computes in single precision (0.03 m steps 300 km out), so its
  origin (``Physics.offset``) is the floor plan's centre rounded to whole kilometres
  (``ORIGIN_STEP``): positions are shifted on the way in and back on the way out, in float64, a
  world in UTM coordinates drives as it does at home, and a plan within 500 m of (0, 0) keeps
  pybullet's origin, so its drives are those it gave before the shift existed.
- Walls: one static body whose collision shape is an array of boxes (one per wall rectangle of
  ``FloorPlan.wall_boxes``), 1 m tall; pybullet's broadphase handles one compound body far
  faster than dozens of separate ones.
- Robot: ``robot.urdf`` shipped beside this file (``--robot diffbot``), or pybullet_data's
  husky (``--robot husky``). Wheels are found by joint name and driven with VELOCITY_CONTROL and
  an explicit maximum force; friction is set so commanded wheel speeds become ground speed
  (wheels 1.0 on a 1.0 floor, the caster frictionless).
"""

from __future__ import annotations

import contextlib
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from robot_ipp.files import flush_standard_streams


@contextlib.contextmanager
def quiet_stdout(fds: tuple[int, ...] = (1,)):
    """Silence C-level writes to stdout (pybullet prints URDF notes there), so that ``--json``
    output stays parseable; ``fds=(1, 2)`` silences stderr too."""
    flush_standard_streams()
    saved = {}
    for fd in fds:
        try:
            saved[fd] = os.dup(fd)
        except OSError:  # not open: nothing to silence
            pass
    try:
        with open(os.devnull, "wb") as null:
            for fd in saved:
                os.dup2(null.fileno(), fd)
            yield
    finally:
        for fd, keep in saved.items():
            os.dup2(keep, fd)
            os.close(keep)


with quiet_stdout((1, 2)):  # its build-time banner goes to stderr: a one-line error stays one line
    import pybullet
    import pybullet_data
    from pybullet_utils.bullet_client import BulletClient

from robot_ipp.errors import UserError  # noqa: E402
from robot_ipp.world import World  # noqa: E402

TIME_STEP = 1.0 / 240.0
WALL_HEIGHT = 1.0
SOLVER_ITERATIONS = 10
MAX_COMPOUND = 16
URDF_PATH = Path(__file__).with_name("robot.urdf")
ORIGIN_STEP = 1000.0
"""pybullet's origin is a multiple of this [m] (the floor plan's centre, rounded): coordinates in
pybullet stay within about 500 m plus half the plan of it, where its single precision resolves
0.1 mm or better"""


@dataclass(frozen=True)
class RobotSpec:
    """A differential-drive robot model: where its URDF is and how to drive it."""

    name: str
    urdf: Path
    left: tuple[str, ...]
    """joint names of the left wheels."""
    right: tuple[str, ...]
    wheel_radius: float
    """[m]"""
    track: float
    """distance between left and right wheel contact lines [m] (skid steer: the effective one)."""
    max_force: float
    """wheel motor force limit [N m]."""
    spawn_z: float
    """height of the base origin above the floor when resting [m]."""
    half_length: float
    """half the footprint's longest side [m] (how close to a wall the centre may come)."""
    passive: tuple[str, ...] = ()
    """links with zero friction (casters)."""


ROBOTS = {
    "diffbot": RobotSpec("diffbot", URDF_PATH, ("left_wheel_joint",), ("right_wheel_joint",), 0.05, 0.27, 4.0, 0.05,
                         0.25, passive=("caster",)),
    "husky": RobotSpec("husky", Path(pybullet_data.getDataPath()) / "husky" / "husky.urdf",
                       ("front_left_wheel", "rear_left_wheel"), ("front_right_wheel", "rear_right_wheel"),
                       # skid steering: the effective track (wheel scrub) is ~3.5x the geometric 0.571 m,
                       # calibrated in pybullet so a commanded turn rate is met (tested)
                       0.17775, 2.0, 40.0, 0.01, 0.5),
}


def robot_spec(name: str) -> RobotSpec:
    if name not in ROBOTS:
        raise UserError(f"unknown robot '{name}'; known: {', '.join(ROBOTS)}")
    return ROBOTS[name]


class Physics:
    """One DIRECT pybullet client with the world's walls and one robot on the floor."""

    def __init__(self, world: World, robot: RobotSpec, start_xy: np.ndarray, start_yaw: float):
        self.world = world
        self.spec = robot
        with quiet_stdout():
            self.client = BulletClient(connection_mode=pybullet.DIRECT)
        c = self.client
        c.setAdditionalSearchPath(pybullet_data.getDataPath())
        c.setGravity(0, 0, -9.81)
        c.setTimeStep(TIME_STEP)
        # 10 solver iterations (default 50): a wheeled robot on a flat floor needs no more (commanded
        # speeds are still met, tested), and a step costs half as much
        c.setPhysicsEngineParameter(fixedTimeStep=TIME_STEP, numSubSteps=0, numSolverIterations=SOLVER_ITERATIONS)
        xmin, xmax, ymin, ymax = world.floorplan.extent
        self.offset = np.round(np.array([(xmin + xmax) / 2, (ymin + ymax) / 2]) / ORIGIN_STEP) * ORIGIN_STEP
        half = [(xmax - xmin) / 2 + 1.0, (ymax - ymin) / 2 + 1.0, 0.05]
        floor_shape = c.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half)
        self.floor = c.createMultiBody(0, floor_shape, -1, [*self._local(((xmin + xmax) / 2, (ymin + ymax) / 2)), -0.05])
        c.changeDynamics(self.floor, -1, lateralFriction=1.0)
        self.walls = self._build_walls()
        orn = c.getQuaternionFromEuler([0, 0, float(start_yaw)])
        try:
            with quiet_stdout():
                self.robot = c.loadURDF(str(robot.urdf), [*self._local(start_xy), robot.spawn_z], orn)
        except pybullet.error:
            raise UserError(f"cannot load robot URDF {robot.urdf}") from None
        joints = {c.getJointInfo(self.robot, j)[1].decode(): j for j in range(c.getNumJoints(self.robot))}
        links = {c.getJointInfo(self.robot, j)[12].decode(): j for j in range(c.getNumJoints(self.robot))}
        missing = [n for n in robot.left + robot.right if n not in joints]
        if missing:
            raise UserError(f"robot {robot.name}: URDF has no joint(s) {missing}; has {sorted(joints)}")
        self.left = [joints[n] for n in robot.left]
        self.right = [joints[n] for n in robot.right]
        for j in self.left + self.right:
            c.changeDynamics(self.robot, j, lateralFriction=1.0, rollingFriction=0.0, spinningFriction=0.0)
        for name in robot.passive:
            c.changeDynamics(self.robot, links[name], lateralFriction=0.0, rollingFriction=0.0, spinningFriction=0.0)
        # free-spinning wheels: no default motors holding the other joints
        others = [j for j in joints.values() if j not in self.left + self.right]
        if others:
            c.setJointMotorControlArray(self.robot, others, pybullet.VELOCITY_CONTROL, forces=[0.0] * len(others))
        # pybullet reports the base's centre of mass; poses here are of the URDF link frame
        info = c.getDynamicsInfo(self.robot, -1)
        self._com_inv = c.invertTransform(info[3], info[4])
        for _ in range(24):  # settle onto the floor (0.1 s), wheels held still
            self.drive(0.0, 0.0)
            c.stepSimulation()

    def _local(self, xy) -> list[float]:
        """World (x, y) [m] in pybullet's frame."""
        return [float(xy[0] - self.offset[0]), float(xy[1] - self.offset[1])]

    def _build_walls(self) -> int:
        """One static body: compounds of up to ``MAX_COMPOUND`` boxes as its base and fixed links
        (pybullet silently keeps only the first 16 shapes of one collision-shape array)."""
        c = self.client
        boxes, _ = self.world.floorplan.wall_boxes()
        if len(boxes) == 0:
            return -1
        shapes = []
        for i in range(0, len(boxes), MAX_COMPOUND):
            group = boxes[i:i + MAX_COMPOUND]
            half = [[(b[2] - b[0]) / 2, (b[3] - b[1]) / 2, WALL_HEIGHT / 2] for b in group]
            pos = [[*self._local(((b[0] + b[2]) / 2, (b[1] + b[3]) / 2)), WALL_HEIGHT / 2] for b in group]
            shapes.append(c.createCollisionShapeArray([pybullet.GEOM_BOX] * len(group), halfExtents=half,
                                                      collisionFramePositions=pos))
        n = len(shapes) - 1
        body = c.createMultiBody(0, shapes[0], -1, [0, 0, 0],
                                 linkMasses=[0] * n, linkCollisionShapeIndices=shapes[1:], linkVisualShapeIndices=[-1] * n,
                                 linkPositions=[[0, 0, 0]] * n, linkOrientations=[[0, 0, 0, 1]] * n,
                                 linkInertialFramePositions=[[0, 0, 0]] * n, linkInertialFrameOrientations=[[0, 0, 0, 1]] * n,
                                 linkParentIndices=[0] * n, linkJointTypes=[pybullet.JOINT_FIXED] * n,
                                 linkJointAxis=[[0, 0, 1]] * n)
        return body

    def drive(self, w_left: float, w_right: float) -> None:
        """Command wheel angular speeds [rad/s] (VELOCITY_CONTROL, force-limited)."""
        ids = self.left + self.right
        vel = [w_left] * len(self.left) + [w_right] * len(self.right)
        self.client.setJointMotorControlArray(self.robot, ids, pybullet.VELOCITY_CONTROL, targetVelocities=vel,
                                              forces=[self.spec.max_force] * len(ids))

    def step(self) -> None:
        self.client.stepSimulation()

    def pose(self) -> tuple[np.ndarray, float, np.ndarray]:
        """Base link frame: position (3,) [m, world], yaw [rad], orientation quaternion (x, y, z, w)."""
        p, q = self.client.getBasePositionAndOrientation(self.robot)
        p, q = self.client.multiplyTransforms(p, q, *self._com_inv)
        yaw = float(np.arctan2(2 * (q[3] * q[2] + q[0] * q[1]), 1 - 2 * (q[1] ** 2 + q[2] ** 2)))
        return np.array(p) + np.array([*self.offset, 0.0]), yaw, np.array(q)

    def wheel_angles(self) -> tuple[float, float]:
        """Mean joint angle of the left and the right wheels [rad] (the odometry encoders)."""
        st = self.client.getJointStates(self.robot, self.left + self.right)
        k = len(self.left)
        return sum(s[0] for s in st[:k]) / k, sum(s[0] for s in st[k:]) / (len(st) - k)

    def wall_contact(self) -> bool:
        if self.walls < 0:
            return False
        return len(self.client.getContactPoints(bodyA=self.robot, bodyB=self.walls)) > 0

    def wall_at(self, xy) -> bool:
        """Whether a vertical ray at world xy [m] hits the walls body (collision geometry check)."""
        x, y = self._local(xy)
        hit = self.client.rayTest([x, y, WALL_HEIGHT + 1.0], [x, y, 0.1])
        return hit[0][0] == self.walls

    def close(self) -> None:
        try:
            self.client.disconnect()
        except pybullet.error:
            pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
