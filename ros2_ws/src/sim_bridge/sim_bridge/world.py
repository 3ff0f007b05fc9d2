"""PyBullet world: the UR10e with its gripper and wrist F/T sensor, the task board, the belt.

Pure simulation (no rclpy), so it can be stepped and tested directly. Per physics step:
the belt (sim_bridge.belt) steps with its held node at the gripper point, its pull and the
operator's wrench are applied to the gripper body, the joint servos compute their torques,
and PyBullet steps the arm.

Joint servos. The UR10e's position interface as a cascade: a velocity set point that closes
the position error at POSITION_GAIN (plus the command's own rate), capped at the joint
velocity limits, tracked at VELOCITY_GAIN through the arm's inverse dynamics, with torques
capped at the rated joint torques. The arm is stiff (about 10^5 N/m at the tool) but not
rigid: external forces the inverse dynamics does not know (the belt, a person) deflect it,
as they do a real position-controlled arm.

Wrist sensor. PyBullet's joint force/torque sensor on the `tool0-gripper_link` joint, so it
sees the gripper's weight and inertia, the belt's pull and the operator's push; reported as
the wrench the tool side exerts on the sensor, in tool0 axes, about the tool0 origin (a
hanging gripper reads +m g along tool z when tool z points down), with Gaussian noise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet
from pybullet_utils.bullet_client import BulletClient

from belt_common.messages import quaternion_to_rotation, rotation_to_quaternion
from belt_description.robot import RobotConfig, load_robot_config
from belt_description.task_board import TaskBoard, load_task_board
from sim_bridge.belt import (
    BeltParameters,
    BoardSolids,
    ElasticBelt,
    resample_closed,
    seated_path,
    start_path,
)
from sim_bridge.evaluation import seating, strand_contact
from sim_bridge.truth import Truth, nominal_truth, true_board

GRAVITY = -9.81         # m/s^2
POSITION_GAIN = 150.0   # 1/s (with the velocity loop: damping ratio 0.8)
VELOCITY_GAIN = 400.0   # 1/s, well inside the 500 Hz step's stability (gain x dt < 1)
SENSOR_JOINT = 'tool0-gripper_link'
HANDLE_FORCE_NOISE = 0.5  # N, std of the guidance handle's force sensor
GRASP_REACH = 0.01      # m: the gripper can close on belt within this of its point
SETTLE_TIME = 0.4       # s of belt settling at reset (arm held), before the episode starts
START_STRETCH = 0.005   # the start shape is built 0.5 % longer than the belt (it then settles)


@dataclass(frozen=True)
class JointReading:
    position: np.ndarray  # rad
    velocity: np.ndarray  # rad/s
    effort: np.ndarray    # N m, applied motor torque


@dataclass(frozen=True)
class SensorNoise:
    force: float = 2.0    # N, standard deviation (UR10e: force precision about 5 N)
    torque: float = 0.1   # N m (UR10e: torque precision about 0.2 N m)


def _quaternion_xyzw(rotation: np.ndarray) -> list[float]:
    """PyBullet's quaternion order (x, y, z, w) from a rotation matrix."""
    return rotation_to_quaternion(rotation).tolist()


class SimWorld:
    """UR10e + task board + belt in a PyBullet physics server of its own."""

    def __init__(self, timestep: float = 0.002, gui: bool = False,
                 robot: RobotConfig | None = None, board: TaskBoard | None = None,
                 truth: Truth | None = None, with_belt: bool = True,
                 noise: SensorNoise = SensorNoise(), belt_substeps: int | None = None) -> None:
        if not 1e-4 <= timestep <= 0.01:
            raise ValueError(f'timestep must be within [1e-4, 0.01] s, got {timestep}')
        self.timestep = timestep
        self.robot_config = robot or load_robot_config()
        self.nominal_board = board or load_task_board()
        self.with_belt = with_belt
        self.noise = noise
        self.belt_substeps = belt_substeps
        self.client = BulletClient(connection_mode=pybullet.GUI if gui else pybullet.DIRECT)
        self.truth = truth or nominal_truth(self.nominal_board)
        self.reset()

    # --- building ------------------------------------------------------------------------
    def reset(self, truth: Truth | None = None, q: np.ndarray | None = None,
              belt_shape: str = 'start', board_p_grasp: np.ndarray | None = None,
              noise_seed: int | None = None) -> None:
        """Rebuild the world from scratch (deterministic for the same arguments).

        belt_shape: 'start' (looped on the start pulley, held at the gripper, settled) or
        'seated' (on both pitch circles, released, settled). q: the arm's pose (default
        home); board_p_grasp: where the gripper holds the belt at the start (default the
        task's grasp point; q must put gripper_tcp there).
        """
        if belt_shape not in ('start', 'seated'):
            raise ValueError(f"belt_shape must be 'start' or 'seated', got {belt_shape!r}")
        if truth is not None:
            self.truth = truth
        self.board = true_board(self.nominal_board, self.truth)
        seed = self.truth.seed if noise_seed is None else noise_seed
        self._rng = np.random.default_rng(0 if seed is None else seed)
        self._handle_rng = np.random.default_rng([1, 0 if seed is None else seed])
        client = self.client
        client.resetSimulation()
        client.setGravity(0.0, 0.0, GRAVITY)
        client.setTimeStep(self.timestep)
        self.robot_id = client.loadURDF(str(self.robot_config.urdf), useFixedBase=True,
                                        flags=pybullet.URDF_USE_INERTIA_FROM_FILE)
        infos = [client.getJointInfo(self.robot_id, index)
                 for index in range(client.getNumJoints(self.robot_id))]
        joints = {info[1].decode(): info[0] for info in infos}
        # PyBullet's link index is its parent joint's index.
        self.link_indices = {info[12].decode(): info[0] for info in infos}
        self.joint_indices = [joints[name] for name in self.robot_config.joint_names]
        for link in range(-1, client.getNumJoints(self.robot_id)):
            # No invented air damping: the servos' inverse dynamics must match the arm.
            client.changeDynamics(self.robot_id, link, linearDamping=0.0, angularDamping=0.0)
        # Torque control: switch off PyBullet's default velocity motors.
        client.setJointMotorControlArray(self.robot_id, self.joint_indices,
                                         pybullet.VELOCITY_CONTROL,
                                         forces=[0.0] * len(self.joint_indices))
        self.sensor_joint = joints[SENSOR_JOINT]
        client.enableJointForceTorqueSensor(self.robot_id, self.sensor_joint, True)
        self.board_bodies = {primitive.name: self._add_static(primitive)
                             for primitive in self.board.collision_primitives()}
        self._gripper_link = self.link_indices['gripper_link']
        self._tcp_link = self.link_indices[self.robot_config.gripper_frame]
        self._tool_link = self.link_indices[self.robot_config.tool_frame]
        # gripper_tcp in the gripper link's frame (its joint's origin, a fixed offset).
        self.robot_config_tcp_offset = np.array(client.getJointInfo(self.robot_id,
                                                                    self._tcp_link)[14])
        self._human_force = np.zeros(3)
        self._human_torque = np.zeros(3)
        self.set_arm(self.robot_config.home if q is None else q)
        self.belt = self._make_belt(belt_shape, board_p_grasp) if self.with_belt else None
        self.steps = 0
        self._command_step = 0
        self.peak_tension = 0.0
        self.max_edge_stretch = 0.0
        self.max_belt_speed = 0.0
        self.elongation_rate = 0.0
        self.fault: str | None = None  # the first simulation fault of the episode

    def set_arm(self, q: np.ndarray) -> None:
        """Place the arm at q at rest and hold it there."""
        for index, position in zip(self.joint_indices, q):
            self.client.resetJointState(self.robot_id, index, float(position), 0.0)
        self._q_target = np.asarray(q, dtype=float).copy()
        self._q_target_rate = np.zeros(len(self.joint_indices))
        self._feed_forward_steps = 0
        self._command_step = getattr(self, 'steps', 0)

    def _make_belt(self, shape: str, board_p_grasp: np.ndarray | None) -> ElasticBelt:
        truth, board = self.truth, self.board
        parameters = BeltParameters(
            rest_length=truth.rest_length, axial_stiffness=truth.axial_stiffness,
            damping=truth.damping, friction=truth.friction,
            diameter=board.belt.cross_section_diameter,
            **({} if self.belt_substeps is None else {'substeps': self.belt_substeps}))
        solids = BoardSolids(board)
        if shape == 'start':
            board_path = start_path(board, truth.rest_length, START_STRETCH, board_p_grasp)
        else:
            board_path = seated_path(board)
        base_path = (board.base_T_board[:3, :3] @ resample_closed(board_path,
                                                                  parameters.nodes).T).T \
            + board.base_T_board[:3, 3]
        belt = ElasticBelt(parameters, solids, base_path)
        if shape == 'start':
            tcp = self.gripper_position()
            if not belt.grasp(tcp, GRASP_REACH):
                raise ValueError('the start pose does not put the gripper at the grasp point')
        for _ in range(round(SETTLE_TIME / self.timestep)):
            belt.step(self.timestep, self.gripper_position() if shape == 'start' else None)
        return belt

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

    # --- inputs --------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Simulated seconds since the last reset."""
        return self.steps * self.timestep

    def command(self, q_target: np.ndarray) -> None:
        """Set the joint servo targets (rad, driver order).

        The targets' rate since the previous command feeds forward for as many steps as
        that command interval lasted (commands from a wall-clock controller arrive every
        step or two, not exactly once per step); then the servo holds.
        """
        q_target = np.asarray(q_target, dtype=float)
        limits = self.robot_config.urdf_limits.velocity
        interval = max(1, self.steps - self._command_step)
        self._q_target_rate = np.clip((q_target - self._q_target) / (interval * self.timestep),
                                      -limits, limits)
        self._feed_forward_steps = interval
        self._command_step = self.steps
        self._q_target = q_target.copy()

    def set_external_wrench(self, base_force: np.ndarray, base_torque: np.ndarray) -> None:
        """The operator's wrench on the tool (base axes, about the tool0 origin), applied
        every step until changed."""
        self._human_force = np.asarray(base_force, dtype=float).copy()
        self._human_torque = np.asarray(base_torque, dtype=float).copy()

    def grasp(self) -> bool:
        """Close the gripper on the belt if some of it is within reach."""
        return self.belt is not None and self.belt.grasp(self.gripper_position(), GRASP_REACH)

    def release(self) -> None:
        if self.belt is not None:
            self.belt.release()

    @property
    def holding(self) -> bool:
        return self.belt is not None and self.belt.held is not None

    # --- stepping ------------------------------------------------------------------------
    def step(self) -> None:
        """Advance one timestep."""
        client = self.client
        tcp = self.gripper_position()
        if self.belt is not None and self.fault is None:
            self.belt.step(self.timestep, tcp)
            fault = self.belt.fault()
            if fault is not None:
                # The belt's state is no belt's any more: it stops (and pulls on nothing)
                # for the rest of the episode, whose evaluation names the fault.
                self.fault = f'{fault} at {self.time + self.timestep:.3f} s'
                self.belt.release()
            else:
                if self.holding:
                    client.applyExternalForce(self.robot_id, self._gripper_link,
                                              list(self.belt.gripper_force), list(tcp),
                                              pybullet.WORLD_FRAME)
                self._record_belt()
        if np.any(self._human_force) or np.any(self._human_torque):
            tool = client.getLinkState(self.robot_id, self._tool_link,
                                       computeForwardKinematics=True)[4]
            client.applyExternalForce(self.robot_id, self._gripper_link,
                                      list(self._human_force), list(tool), pybullet.WORLD_FRAME)
            client.applyExternalTorque(self.robot_id, self._gripper_link,
                                       list(self._human_torque), pybullet.WORLD_FRAME)
        self._apply_servo()
        client.stepSimulation()
        self.steps += 1
        self._feed_forward_steps -= 1
        if self._feed_forward_steps <= 0:
            self._q_target_rate = np.zeros(len(self.joint_indices))

    def _record_belt(self) -> None:
        belt = self.belt
        self.elongation_rate = belt.elongation_rate
        self.peak_tension = max(self.peak_tension, belt.tension())
        self.max_edge_stretch = max(self.max_edge_stretch, belt.max_edge_stretch())
        self.max_belt_speed = max(self.max_belt_speed, belt.max_speed())

    def _apply_servo(self) -> None:
        limits = self.robot_config.urdf_limits
        reading = self.joints()
        velocity = np.clip(POSITION_GAIN * (self._q_target - reading.position)
                           + self._q_target_rate, -limits.velocity, limits.velocity)
        acceleration = VELOCITY_GAIN * (velocity - reading.velocity)
        position, rate = list(reading.position), list(reading.velocity)
        hold = np.array(self.client.calculateInverseDynamics(self.robot_id, position, rate,
                                                            [0.0] * len(position)))
        drive = np.array(self.client.calculateInverseDynamics(
            self.robot_id, position, rate, list(acceleration))) - hold
        # Within the rated torques, scale the whole acceleration rather than clip joint by
        # joint: clipping one joint would let the others' reactions spin it past its limit.
        headroom = np.maximum(limits.effort - np.abs(hold), 0.0)
        with np.errstate(divide='ignore', invalid='ignore'):
            scales = np.where(np.abs(drive) > headroom, headroom / np.abs(drive), 1.0)
        torque = hold + float(np.min(scales)) * drive - self._belt_load_torque(reading.position)
        torque = np.clip(torque, -limits.effort, limits.effort)
        self.client.setJointMotorControlArray(self.robot_id, self.joint_indices,
                                              pybullet.TORQUE_CONTROL, forces=list(torque))
        self._last_torque = torque

    def _belt_load_torque(self, q: np.ndarray) -> np.ndarray:
        """Joint torques of the belt's pull on the gripper (J^T F), which the servos reject.

        The belt is far stiffer locally (about 10^5 N/m per edge) than a wrist joint is
        heavy, so feeding its force to the arm one step late would ring at 250 Hz; the UR's
        joint controllers reject such a slowly varying load, and so do these. The wrist
        sensor still reads the pull, and the operator's wrench is not rejected.
        """
        if not self.holding:
            return np.zeros(len(q))
        tcp_in_link = self.robot_config_tcp_offset
        linear, _ = self.client.calculateJacobian(
            self.robot_id, self._gripper_link, list(tcp_in_link), list(q), [0.0] * len(q),
            [0.0] * len(q))
        return np.asarray(linear).T @ self.belt.gripper_force

    # --- outputs -------------------------------------------------------------------------
    def joints(self) -> JointReading:
        states = self.client.getJointStates(self.robot_id, self.joint_indices)
        effort = getattr(self, '_last_torque', np.zeros(len(states)))
        return JointReading(np.array([state[0] for state in states]),
                            np.array([state[1] for state in states]), np.array(effort))

    def link_pose(self, link: int) -> np.ndarray:
        state = self.client.getLinkState(self.robot_id, link, computeForwardKinematics=True)
        pose = np.eye(4)
        pose[:3, :3] = quaternion_to_rotation(state[5])
        pose[:3, 3] = state[4]
        return pose

    def gripper_position(self) -> np.ndarray:
        """gripper_tcp in the base frame (m)."""
        return np.array(self.client.getLinkState(self.robot_id, self._tcp_link,
                                                 computeForwardKinematics=True)[4])

    def tool_pose(self) -> np.ndarray:
        return self.link_pose(self._tool_link)

    def wrench_exact(self) -> np.ndarray:
        """(Fx, Fy, Fz, Mx, My, Mz) the tool side exerts on the wrist sensor, tool0 axes."""
        # PyBullet reports what the parent (flange side) exerts on the child: the opposite.
        return -np.array(self.client.getJointState(self.robot_id, self.sensor_joint)[2])

    def wrench(self) -> np.ndarray:
        """The wrist sensor's reading: wrench_exact plus the sensor's noise."""
        noise = np.concatenate([self._rng.normal(0.0, self.noise.force, 3),
                                self._rng.normal(0.0, self.noise.torque, 3)])
        return self.wrench_exact() + noise

    def handle_force(self) -> np.ndarray:
        """The guidance handle's sensor (base axes, N): the operator's push alone, with
        noise of `HANDLE_FORCE_NOISE`. Hand-guiding handles carry a sensor of their own so
        that what the person does is not mixed with the process forces the wrist reads (here
        the belt's pull, tens of newtons)."""
        return self._human_force + self._handle_rng.normal(0.0, HANDLE_FORCE_NOISE, 3)

    def pulley_poses(self) -> dict[str, np.ndarray]:
        """True poses of the pulleys' groove centres, base frame."""
        return {name: self.board.base_T_pulley(name) for name in self.board.pulleys}

    def evaluate(self, tension_limit: float) -> dict:
        """Seating metrics of the episode so far (see sim_bridge.evaluation)."""
        metrics: dict = {'episode_duration_s': self.time}
        if self.belt is None:
            return {**metrics, 'success': False, 'seated': False, 'reason': 'no belt'}
        if self.fault is not None:
            return {**metrics, 'success': False, 'seated': False,
                    'simulation_fault': self.fault, 'peak_tension_n': self.peak_tension,
                    'tension_limit_n': tension_limit,
                    'reason': f'simulation fault: {self.fault}'}
        metrics.update(seating(self.belt.board_positions(), self.board))
        metrics.update(strand_contact(self.belt.closest_strands(),
                                      self.belt.parameters.diameter))
        metrics.update({
            'released': not self.holding,
            'tension_n': self.belt.tension(),
            'elongation_m': self.belt.elongation(),
            'peak_tension_n': self.peak_tension,
            'tension_limit_n': tension_limit,
            'peak_tension_ok': self.peak_tension < tension_limit,
            'max_edge_stretch_m': self.max_edge_stretch,
            'max_belt_speed_mps': self.max_belt_speed,
        })
        metrics['success'] = bool(metrics['seated'] and metrics['released']
                                  and metrics['peak_tension_ok']
                                  and not metrics['caught_on_itself'])
        return metrics

    def close(self) -> None:
        if self.client is not None:
            self.client.disconnect()
            self.client = None
