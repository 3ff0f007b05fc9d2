"""The hybrid position/force control law, one 500 Hz cycle at a time (pure: no rclpy).

Task frame: a rotation `base_R_task` (fixed, or supplied per cycle) whose three axes are
split by the selection vector S (1 = position-controlled, 0 = force-controlled).
- Position axes follow the reference plus a compliant offset x from an admittance
  `M x_dd + D x_d + K x = F_ext`: an external push moves the tool (K = 0 lets a person
  move it freely along the axis; K > 0 pulls it back to the reference).
- Force axes ignore the reference's position there (the I - S part): they move the tool
  from where the axis was at `v = kp (F - F_set) + ki integral(F - F_set)`, so the force the
  environment exerts on the tool settles at the set-point; the integral is clamped and
  frozen while the speed saturates (anti-windup).
- Orientation follows the reference.
The commanded tool pose becomes joint position targets by damped least-squares
differential IK on the previous command, clamped to the Cartesian speed limit, the joint
velocity limits and the joint position limits, so no command step ever exceeds
`velocity_limit * dt`.

The wrist wrench is low-pass filtered (first order), its bias is removed (`tare`) and the
gravity of the payload below the sensor (mass, centre of mass in the tool frame) is
compensated before it enters the law; an expected interaction wrench (e.g. the belt's
pull predicted by the belt model) can be subtracted as well.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dposv

from belt_common.kinematics import Kinematics

GRAVITY = np.array([0.0, 0.0, -9.81])


def _vector3(value, name: str, minimum: float = -math.inf) -> np.ndarray:
    array = np.asarray(value, dtype=float).reshape(-1)
    if array.shape != (3,) or not np.all(np.isfinite(array)) or np.any(array < minimum):
        raise ValueError(f'{name} must be 3 finite numbers >= {minimum}, got {value!r}')
    return array


@dataclass(frozen=True)
class ControlGains:
    """Gains and limits of the law; every vector is per task axis (x, y, z)."""
    selection: np.ndarray = field(default_factory=lambda: np.ones(3))    # 1 position, 0 force
    mass: np.ndarray = field(default_factory=lambda: np.full(3, 10.0))       # kg
    damping: np.ndarray = field(default_factory=lambda: np.full(3, 300.0))   # N s/m
    stiffness: np.ndarray = field(default_factory=lambda: np.full(3, 500.0))  # N/m
    force_kp: np.ndarray = field(default_factory=lambda: np.full(3, 0.0001))  # m/s per N
    force_ki: np.ndarray = field(default_factory=lambda: np.full(3, 0.001))  # m/s per N s
    force_integral_limit: float = 0.5        # N s
    position_gain: float = 250.0             # 1/s, commanded pose -> tool twist
    orientation_gain: float = 50.0           # 1/s
    max_linear_speed: float = 0.25           # m/s, of the commanded tool point
    max_angular_speed: float = 1.0           # rad/s
    max_compliant_offset: float = 0.10       # m, a push never moves the tool further
    ik_damping: float = 0.01
    wrench_cutoff_hz: float = 20.0

    def __post_init__(self) -> None:
        selection = _vector3(self.selection, 'selection')
        if not np.all(np.isin(selection, (0.0, 1.0))):
            raise ValueError(f'selection must hold 0 (force) or 1 (position), got {selection}')
        object.__setattr__(self, 'selection', selection)
        for name in ('mass', 'damping'):
            value = _vector3(getattr(self, name), name)
            if np.any(value <= 0.0):
                raise ValueError(f'{name} must be positive, got {value}')
            object.__setattr__(self, name, value)
        for name in ('stiffness', 'force_kp', 'force_ki'):
            object.__setattr__(self, name, _vector3(getattr(self, name), name, minimum=0.0))
        for name in ('force_integral_limit', 'position_gain', 'orientation_gain',
                     'max_linear_speed', 'max_angular_speed', 'max_compliant_offset',
                     'ik_damping', 'wrench_cutoff_hz'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'{name} must be positive and finite, got {value}')


@dataclass(frozen=True)
class Payload:
    """What hangs below the wrist sensor: its weight is not an external force."""
    mass: float = 0.0                                            # kg
    center_of_mass: np.ndarray = field(default_factory=lambda: np.zeros(3))  # tool frame, m


@dataclass(frozen=True)
class Reference:
    """What the tool should do this cycle, in the robot base frame."""
    position: np.ndarray                      # (3,) m
    rotation: np.ndarray                      # (3, 3)
    velocity: np.ndarray | None = None        # (3,) m/s feedforward
    base_R_task: np.ndarray | None = None     # task frame, default the base frame
    force_setpoint: np.ndarray | None = None  # (3,) N on the force axes, task frame
    expected_wrench: np.ndarray | None = None  # (6,) base frame, subtracted from the sensor


@dataclass(frozen=True)
class CycleOutput:
    q_command: np.ndarray        # (6,) joint targets
    base_T_tool: np.ndarray      # measured tool pose (FK of the measured joints)
    correction: np.ndarray       # (3,) measured tool position minus reference position
    external_force: np.ndarray   # (3,) compensated external force on the tool, base frame
    compliant_offset: np.ndarray  # (3,) task frame offset the law adds to the reference
    speed_limited: bool          # the Cartesian speed limit cut this cycle's step


class HybridControlLaw:
    """State and step of the law; `reset` it from the measured joints before the first step."""

    def __init__(self, kinematics: Kinematics, gains: ControlGains, dt: float,
                 payload: Payload = Payload(), frame: str | None = None) -> None:
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f'dt must be positive, got {dt}')
        self.kinematics = kinematics
        self.dt = dt
        self.payload = payload
        self.frame = frame or kinematics.config.gripper_frame
        self.velocity_step = kinematics.config.urdf_limits.velocity * dt
        self.lower, self.upper = kinematics.lower, kinematics.upper
        self.set_gains(gains)
        self.q_command: np.ndarray | None = None
        self.reset_interaction()
        self.bias = np.zeros(6)

    @property
    def payload(self) -> Payload:
        return self._payload

    @payload.setter
    def payload(self, payload: Payload) -> None:
        self._payload = payload
        # The weight's wrench in the tool frame is linear in the tool-frame gravity g:
        # m [g; c x g]; the 6 x 3 map is fixed per payload (np.cross costs 10 us a call).
        cx, cy, cz = np.asarray(payload.center_of_mass, dtype=float)
        self._gravity_map = payload.mass * np.array(
            [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0],
             [0.0, -cz, cy], [cz, 0.0, -cx], [-cy, cx, 0.0]])

    def set_gains(self, gains: ControlGains) -> None:
        self.gains = gains
        self._filter_alpha = 1.0 - math.exp(-2.0 * math.pi * gains.wrench_cutoff_hz * self.dt)
        # Per task axis as plain floats: the axes' scalar dynamics run on these.
        self._axes = tuple(zip((gains.selection == 1.0).tolist(), gains.mass.tolist(),
                               gains.damping.tolist(), gains.stiffness.tolist(),
                               gains.force_kp.tolist(), gains.force_ki.tolist()))
        self._ik_damping_matrix = gains.ik_damping ** 2 * np.eye(6)

    def reset_filter(self) -> None:
        """Restart the wrench filter from the next reading (after a pause in stepping)."""
        self.filtered_wrench = None

    def reset_interaction(self) -> None:
        """Forget compliant offsets, force integrals and the filter (e.g. after a hold)."""
        # Per task axis (x, y, z), as lists of floats (see `_axis_targets`).
        self._offset = [0.0] * 3           # position axes: the admittance's offset (m)
        self._offset_velocity = [0.0] * 3  # m/s
        self._force_integral = [0.0] * 3   # force axes: integral of the force error (N s)
        self._axis_target: list[float] | None = None  # where each axis was last sent (m)
        self.filtered_wrench: np.ndarray | None = None

    @property
    def offset(self) -> np.ndarray:
        """The admittance's offset of each position axis (task frame, m; 0 on force axes)."""
        return np.array(self._offset)

    @property
    def force_integral(self) -> np.ndarray:
        """The integral of each force axis's error (N s; position axes keep theirs)."""
        return np.array(self._force_integral)

    def reset(self, q_measured: np.ndarray) -> None:
        self.q_command = np.clip(self.kinematics.check_configuration(q_measured),
                                 self.lower, self.upper)
        self.reset_interaction()

    def gravity_wrench(self, base_R_tool: np.ndarray) -> np.ndarray:
        """The payload's weight as the sensor reads it (tool frame force, torque)."""
        return self._gravity_map @ (base_R_tool.T @ GRAVITY)

    def tare(self, wrench_tool: np.ndarray, q_measured: np.ndarray) -> None:
        """Take the current reading (minus the payload's weight) as the sensor's bias."""
        base_R_tool = self.kinematics.frame_pose(q_measured, self.frame)[:3, :3]
        self.bias = np.asarray(wrench_tool, dtype=float) - self.gravity_wrench(base_R_tool)
        self.filtered_wrench = None

    def sense(self, wrench_tool: np.ndarray, base_R_tool: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
        """A wrist reading into the filter; the reading and the filter's output, both bias-
        and gravity-compensated, in the base frame (force, torque).

        The law acts on the filtered wrench; safety limits check the unfiltered one (the
        filter would delay a hold by cycles).
        """
        wrench_tool = np.asarray(wrench_tool, dtype=float)
        if self.filtered_wrench is None:
            self.filtered_wrench = wrench_tool.copy()
        else:
            self.filtered_wrench += self._filter_alpha * (wrench_tool - self.filtered_wrench)
        # Both at once: one compensation, one rotation of their forces and torques.
        tool = np.array((wrench_tool, self.filtered_wrench)) - (
            self.bias + self.gravity_wrench(base_R_tool))
        base = (tool.reshape(4, 3) @ base_R_tool.T).reshape(2, 6)
        return base[0], base[1]

    def step(self, q_measured: np.ndarray, wrench_tool: np.ndarray | None,
             reference: Reference, base_T_tool: np.ndarray | None = None,
             guidance_force: np.ndarray | None = None,
             external: np.ndarray | None = None) -> CycleOutput:
        """One cycle; without a wrench (None) the law only tracks the reference.

        `base_T_tool`: the measured tool pose, if the caller has computed it already.
        `guidance_force`: a guidance handle's reading (base frame, N): the admittance then
        yields to it alone, while the force axes keep regulating the wrist's force.
        `external`: the filtered wrench `sense` returned for this cycle's reading, if the
        caller has sensed it already (`wrench_tool` is then not read).
        """
        if self.q_command is None:
            raise RuntimeError('reset() the law from the measured joints before stepping')
        gains, dt = self.gains, self.dt
        if base_T_tool is None:
            base_T_tool = self.kinematics.frame_pose(q_measured, self.frame)
        if external is None:
            external = (np.zeros(6) if wrench_tool is None else
                        self.sense(wrench_tool, base_T_tool[:3, :3])[1])
        if reference.expected_wrench is not None:
            external = external - reference.expected_wrench
        base_R_task = reference.base_R_task
        force_task = external[:3] if base_R_task is None else base_R_task.T @ external[:3]
        pushed = force_task
        if guidance_force is not None:
            pushed = (guidance_force if base_R_task is None
                      else base_R_task.T @ np.asarray(guidance_force, dtype=float))
        command_pose, jacobian = self.kinematics.frame_pose_and_jacobian(self.q_command,
                                                                         self.frame)
        if base_R_task is None:
            reference_task, velocity_task = reference.position, reference.velocity
            if self._axis_target is None:
                self._axis_target = command_pose[:3, 3].tolist()
        else:
            reference_task = base_R_task.T @ reference.position
            velocity_task = (None if reference.velocity is None
                             else base_R_task.T @ reference.velocity)
            if self._axis_target is None:
                self._axis_target = (base_R_task.T @ command_pose[:3, 3]).tolist()
        setpoint = (0.0, 0.0, 0.0) if reference.force_setpoint is None else \
            np.asarray(reference.force_setpoint, dtype=float).tolist()
        target_task, feedforward_task = self._axis_targets(
            force_task.tolist(), np.asarray(pushed, dtype=float).tolist(), setpoint,
            reference_task.tolist(), None if velocity_task is None else velocity_task.tolist())
        target = np.array(target_task)
        if base_R_task is not None:
            target = base_R_task @ target
        if feedforward_task is None:
            feedforward = 0.0
        elif base_R_task is None:
            feedforward = np.array(feedforward_task)
        else:
            feedforward = base_R_task @ np.array(feedforward_task)
        linear = feedforward + gains.position_gain * (target - command_pose[:3, 3])
        speed_limit = gains.max_linear_speed
        angular = gains.orientation_gain * pin.log3(reference.rotation @ command_pose[:3, :3].T)
        speed = math.sqrt(float(linear @ linear))
        speed_limited = speed > speed_limit
        if speed_limited:
            linear *= speed_limit / speed
        spin = math.sqrt(float(angular @ angular))
        if spin > gains.max_angular_speed:
            angular *= gains.max_angular_speed / spin
        twist = np.concatenate([linear, angular])
        # J J^T + lambda^2 I is symmetric positive definite: a Cholesky solve (LAPACK's
        # dposv directly; numpy's general solve spends 5 us of its 7 in Python).
        _, solved, info = dposv(jacobian @ jacobian.T + self._ik_damping_matrix, twist)
        if info != 0:
            raise ValueError(f'damped least squares: the Jacobian at {self.q_command} '
                             f'is not finite (LAPACK dposv info {info})')
        joint_velocity = jacobian.T @ solved
        step = np.minimum(np.maximum(joint_velocity * dt, -self.velocity_step),
                          self.velocity_step)
        self.q_command = np.minimum(np.maximum(self.q_command + step, self.lower), self.upper)
        return CycleOutput(q_command=self.q_command.copy(), base_T_tool=base_T_tool,
                           correction=base_T_tool[:3, 3] - reference.position,
                           external_force=external[:3], compliant_offset=self.offset,
                           speed_limited=speed_limited)

    def _axis_targets(self, force: list[float], pushed: list[float], setpoint: list[float],
                      reference: list[float], velocity: list[float] | None
                      ) -> tuple[list[float], list[float] | None]:
        """Each task axis's target position and feedforward velocity (task frame).

        The axes are independent scalar systems, so they run as floats: on three numbers
        each numpy call cost a microsecond, 40 of them a cycle.
        - Position axis: the reference plus the admittance's offset, `M x_dd + D x_d + K x =
          pushed` by semi-implicit Euler, the offset bounded (at the bound it stops there
          rather than pushing on); the reference velocity as feedforward.
        - Force axis: ignores the reference (the I - S part) and moves from where it was at
          `v = kp (F - F_set) + ki integral(F - F_set)`, capped at the linear speed limit;
          the integral is clamped, and frozen while the speed saturates (anti-windup).
        """
        gains, dt = self.gains, self.dt
        speed_limit, integral_limit = gains.max_linear_speed, gains.force_integral_limit
        bound = gains.max_compliant_offset
        offset, offset_velocity = self._offset, self._offset_velocity
        integral, target = self._force_integral, self._axis_target
        feedforward = None if velocity is None else [0.0, 0.0, 0.0]
        for axis, (is_position, mass, damping, stiffness, kp, ki) in enumerate(self._axes):
            if is_position:
                acceleration = (pushed[axis] - damping * offset_velocity[axis]
                                - stiffness * offset[axis]) / mass
                admittance_velocity = offset_velocity[axis] + acceleration * dt
                unclamped = offset[axis] + admittance_velocity * dt
                offset[axis] = min(max(unclamped, -bound), bound)
                offset_velocity[axis] = (admittance_velocity if offset[axis] == unclamped
                                         else 0.0)
                target[axis] = reference[axis] + offset[axis]
                if velocity is not None:
                    feedforward[axis] = velocity[axis]
            else:
                error = force[axis] - setpoint[axis]
                speed = kp * error + ki * integral[axis]
                if abs(speed) <= speed_limit:
                    integral[axis] = min(max(integral[axis] + error * dt, -integral_limit),
                                         integral_limit)
                speed = min(max(speed, -speed_limit), speed_limit)
                offset[axis] = offset_velocity[axis] = 0.0
                target[axis] = target[axis] + speed * dt
        return list(target), feedforward
