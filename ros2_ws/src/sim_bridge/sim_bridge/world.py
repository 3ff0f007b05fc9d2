"""PyBullet world: the UR10e from the shared URDF on a fixed base and the task board.

Pure simulation (no rclpy), so it can be stepped and tested directly. The joint servos are
PyBullet's position motors limited to the UR10e's joint velocity and effort limits, which
is how the real arm's position interface behaves at the level a path follower sees.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet
from pybullet_utils.bullet_client import BulletClient
from scipy.spatial.transform import Rotation

from belt_description.robot import RobotConfig, load_robot_config
from belt_description.task_board import TaskBoard, load_task_board

GRAVITY = -9.81  # m/s^2
SERVO_TIME_CONSTANT = 0.004  # s, two physics steps at 500 Hz


@dataclass(frozen=True)
class JointReading:
    position: np.ndarray  # rad
    velocity: np.ndarray  # rad/s
    effort: np.ndarray    # N m, applied motor torque


def _quaternion_xyzw(rotation: np.ndarray) -> list[float]:
    """PyBullet's quaternion order (x, y, z, w) from a rotation matrix."""
    return list(Rotation.from_matrix(rotation).as_quat())


class SimWorld:
    """UR10e + task board in a PyBullet physics server of its own."""

    def __init__(self, timestep: float = 0.002, gui: bool = False,
                 robot: RobotConfig | None = None, board: TaskBoard | None = None) -> None:
        if not 1e-4 <= timestep <= 0.01:
            raise ValueError(f'timestep must be within [1e-4, 0.01] s, got {timestep}')
        self.timestep = timestep
        self.robot_config = robot or load_robot_config()
        self.board = board or load_task_board()
        self.client = BulletClient(connection_mode=pybullet.GUI if gui else pybullet.DIRECT)
        self.client.setGravity(0.0, 0.0, GRAVITY)
        self.client.setTimeStep(timestep)
        self.robot_id = self.client.loadURDF(
            str(self.robot_config.urdf), useFixedBase=True,
            flags=pybullet.URDF_USE_INERTIA_FROM_FILE)
        infos = [self.client.getJointInfo(self.robot_id, index)
                 for index in range(self.client.getNumJoints(self.robot_id))]
        joints = {info[1].decode(): info[0] for info in infos}
        # PyBullet's link index is its parent joint's index.
        self.link_indices = {info[12].decode(): info[0] for info in infos}
        self.joint_indices = [joints[name] for name in self.robot_config.joint_names]
        self.board_bodies = {primitive.name: self._add_static(primitive)
                             for primitive in self.board.collision_primitives()}
        self.steps = 0
        self.reset(self.robot_config.home)

    @property
    def time(self) -> float:
        """Simulated seconds since the last reset."""
        return self.steps * self.timestep

    def reset(self, q: np.ndarray) -> None:
        for index, position in zip(self.joint_indices, q):
            self.client.resetJointState(self.robot_id, index, float(position), 0.0)
        self.command(q)
        self.steps = 0

    def command(self, q_target: np.ndarray) -> None:
        """Set the joint servo targets (rad, driver order)."""
        self._q_target = np.asarray(q_target, dtype=float).copy()

    def step(self) -> None:
        """Advance one timestep with the servos driving toward the current targets."""
        self._apply_servo()
        self.client.stepSimulation()
        self.steps += 1

    def _apply_servo(self) -> None:
        # The UR10e's joint servos, seen from the position interface: a velocity loop that
        # closes the position error within SERVO_TIME_CONSTANT, capped at the joint
        # velocity limits and driven by at most the rated joint torques.
        limits = self.robot_config.urdf_limits
        error = self._q_target - self.joints().position
        velocity = np.clip(error / SERVO_TIME_CONSTANT, -limits.velocity, limits.velocity)
        self.client.setJointMotorControlArray(
            self.robot_id, self.joint_indices, pybullet.VELOCITY_CONTROL,
            targetVelocities=list(velocity), forces=list(limits.effort))

    def joints(self) -> JointReading:
        states = self.client.getJointStates(self.robot_id, self.joint_indices)
        return JointReading(np.array([state[0] for state in states]),
                            np.array([state[1] for state in states]),
                            np.array([state[3] for state in states]))

    def close(self) -> None:
        if self.client is not None:
            self.client.disconnect()
            self.client = None

    def _add_static(self, primitive) -> int:
        if primitive.shape == 'box':
            half_extents = [0.5 * extent for extent in primitive.size]
            collision = self.client.createCollisionShape(pybullet.GEOM_BOX,
                                                         halfExtents=half_extents)
            visual = self.client.createVisualShape(pybullet.GEOM_BOX, halfExtents=half_extents)
        else:
            radius, length = primitive.size
            collision = self.client.createCollisionShape(pybullet.GEOM_CYLINDER, radius=radius,
                                                         height=length)
            visual = self.client.createVisualShape(pybullet.GEOM_CYLINDER, radius=radius,
                                                   length=length)
        pose = primitive.base_T_primitive
        return self.client.createMultiBody(
            baseMass=0.0, baseCollisionShapeIndex=collision, baseVisualShapeIndex=visual,
            basePosition=list(pose[:3, 3]), baseOrientation=_quaternion_xyzw(pose[:3, :3]))
