"""Forward kinematics, frame Jacobians and damped least-squares IK on Pinocchio.

All poses are `base_T_frame` 4x4 transforms in the URDF root frame (`base_link`); joint
vectors are in the UR driver's order (config/robot.yaml). Jacobians are expressed
LOCAL_WORLD_ALIGNED: rows 0-2 the linear velocity of the frame origin, rows 3-5 the
angular velocity, both in base axes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from belt_description.robot import RobotConfig, load_robot_config


@dataclass(frozen=True)
class IkOptions:
    position_tolerance: float = 1e-6     # m
    rotation_tolerance: float = 1e-6     # rad
    max_iterations: int = 200
    damping: float = 1e-3                # DLS damping (lambda): bounded steps near singularities
    max_step: float = 0.5                # rad, largest joint step per iteration
    position_only: bool = False          # ignore orientation (e.g. a belt-holding point)
    restarts: int = 0                    # extra attempts from random seeds after the given one
    seed: int = 0                        # of those random seeds, for reproducibility


@dataclass(frozen=True)
class IkResult:
    success: bool
    q: np.ndarray               # the converged solution, or the best attempt on failure
    position_error: float       # m, at q
    rotation_error: float       # rad, at q (0 when position_only)
    iterations: int             # over all attempts
    message: str


class Kinematics:
    """Pinocchio model of the robot in `config`, with joint order checked against it."""

    def __init__(self, config: RobotConfig | None = None) -> None:
        self.config = config or load_robot_config()
        self.model = pin.buildModelFromUrdf(str(self.config.urdf))
        self.data = self.model.createData()
        model_joints = tuple(self.model.names[1:])
        if model_joints != self.config.joint_names:
            # The UR chain is serial, so Pinocchio's order must be the driver's order.
            raise ValueError(f'URDF joint order {model_joints} differs from the configured '
                             f'driver order {self.config.joint_names}')
        self._frame_ids: dict[str, int] = {}
        self.lower = self.config.planning_limits.lower
        self.upper = self.config.planning_limits.upper

    @property
    def dof(self) -> int:
        return self.model.nq

    def frame_id(self, frame: str) -> int:
        frame_id = self._frame_ids.get(frame)
        if frame_id is None:  # looked up once per name: 500 Hz loops ask every cycle
            if not self.model.existFrame(frame):
                raise ValueError(f'unknown frame {frame!r}')
            frame_id = self._frame_ids[frame] = self.model.getFrameId(frame)
        return frame_id

    def check_configuration(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape != (self.dof,):
            raise ValueError(f'joint vector must have shape ({self.dof},), got {q.shape}')
        if not np.isfinite(q).all():  # (the method: np.all costs twice as much, and the
            # 500 Hz controller checks two configurations a cycle)
            raise ValueError(f'joint vector must be finite, got {q}')
        return q

    def frame_pose(self, q: np.ndarray, frame: str | None = None) -> np.ndarray:
        """base_T_frame at configuration q (default frame: the gripper)."""
        frame_id = self.frame_id(frame or self.config.gripper_frame)
        pin.forwardKinematics(self.model, self.data, self.check_configuration(q))
        return pin.updateFramePlacement(self.model, self.data, frame_id).homogeneous

    def frame_jacobian(self, q: np.ndarray, frame: str | None = None) -> np.ndarray:
        """6 x dof Jacobian of the frame, LOCAL_WORLD_ALIGNED."""
        frame_id = self.frame_id(frame or self.config.gripper_frame)
        return pin.computeFrameJacobian(self.model, self.data, self.check_configuration(q),
                                        frame_id, pin.LOCAL_WORLD_ALIGNED)

    def frame_pose_and_jacobian(self, q: np.ndarray, frame: str | None = None
                                ) -> tuple[np.ndarray, np.ndarray]:
        """`frame_pose` and `frame_jacobian` at q from one kinematics pass (500 Hz loops)."""
        frame_id = self.frame_id(frame or self.config.gripper_frame)
        jacobian = pin.computeFrameJacobian(self.model, self.data, self.check_configuration(q),
                                            frame_id, pin.LOCAL_WORLD_ALIGNED)
        # computeFrameJacobian places the frame on its way (data.oMf).
        return self.data.oMf[frame_id].homogeneous, jacobian

    def solve_ik(self, base_T_target: np.ndarray, q_seed: np.ndarray,
                 frame: str | None = None, options: IkOptions = IkOptions()) -> IkResult:
        """Damped least-squares IK within the planning limits.

        Reports failure with the best residual (rather than returning a wrong answer) when
        the target is not reached within tolerance, e.g. because it is out of reach.
        """
        base_T_target = np.asarray(base_T_target, dtype=float)
        if base_T_target.shape != (4, 4) or not np.all(np.isfinite(base_T_target)):
            raise ValueError('target must be a finite 4x4 homogeneous transform')
        frame = frame or self.config.gripper_frame
        rng = np.random.default_rng(options.seed)
        seeds = [np.clip(self.check_configuration(q_seed), self.lower, self.upper)]
        seeds += [rng.uniform(self.lower, self.upper) for _ in range(options.restarts)]
        best: IkResult | None = None
        iterations = 0
        for seed in seeds:
            result = self._solve_from(base_T_target, seed, frame, options)
            iterations += result.iterations
            if best is None or (result.position_error + result.rotation_error
                                < best.position_error + best.rotation_error):
                best = result
            if result.success:
                break
        return IkResult(best.success, best.q, best.position_error, best.rotation_error,
                        iterations, best.message)

    def _pose_error(self, base_T_target: np.ndarray, q: np.ndarray, frame: str,
                    position_only: bool) -> np.ndarray:
        current = self.frame_pose(q, frame)
        position_error = base_T_target[:3, 3] - current[:3, 3]
        if position_only:
            return position_error
        rotation_error = pin.log3(base_T_target[:3, :3] @ current[:3, :3].T)
        return np.concatenate([position_error, rotation_error])

    def _solve_from(self, base_T_target: np.ndarray, q: np.ndarray, frame: str,
                    options: IkOptions) -> IkResult:
        rows = 3 if options.position_only else 6
        damping_squared = options.damping ** 2
        for iteration in range(1, options.max_iterations + 1):
            error = self._pose_error(base_T_target, q, frame, options.position_only)
            position_error = float(np.linalg.norm(error[:3]))
            rotation_error = float(np.linalg.norm(error[3:])) if rows == 6 else 0.0
            if (position_error <= options.position_tolerance
                    and rotation_error <= options.rotation_tolerance):
                return IkResult(True, q, position_error, rotation_error, iteration, 'converged')
            # log3(R_target R^T) is the base-frame rotation still to go, so to first order a
            # world-aligned angular velocity reduces it one for one, like the position error.
            jacobian = self.frame_jacobian(q, frame)[:rows]
            step = jacobian.T @ np.linalg.solve(
                jacobian @ jacobian.T + damping_squared * np.eye(rows), error)
            largest = np.max(np.abs(step))
            if largest > options.max_step:
                step *= options.max_step / largest
            q = np.clip(q + step, self.lower, self.upper)
        return IkResult(False, q, position_error, rotation_error, options.max_iterations,
                        f'no convergence in {options.max_iterations} iterations: residual '
                        f'{position_error:.3g} m, {rotation_error:.3g} rad (target out of '
                        f'reach or blocked by joint limits)')
