"""Checks of what a path request (nav_msgs/srv/GetPlan) carries, shared by the nodes that
answer one: the planner's `~/plan` and the policy server's `~/generate_path`.

The goal is the target pulley's pose in the robot base frame; an empty start frame means
the robot's current configuration. A request that cannot be served raises RequestError with
the reason, which the node logs and answers with an empty path.
"""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import PoseStamped

from belt_common.joint_states import FIRST_JOINT_STATE_WAIT, JointStateMonitor
from belt_common.kinematics import IkOptions, Kinematics
from belt_common.messages import pose_to_matrix

QUATERNION_NORM_TOLERANCE = 1e-3
# The target pulley's axis must be the board normal, as the belt model assumes.
MAX_AXIS_TILT = np.radians(5.0)
# A /joint_states sample older than this is not the robot's current configuration.
JOINT_STATE_MAX_AGE = 1.0  # s


class RequestError(ValueError):
    """A path request that cannot be served; says why."""


def pose_matrix(pose: PoseStamped, frame: str, what: str) -> np.ndarray:
    """base_T_pose of a request's pose, which must be finite, in `frame`, with a unit
    quaternion."""
    if pose.header.frame_id != frame:
        raise RequestError(f'{what} must be in frame {frame!r}, got {pose.header.frame_id!r}')
    p, q = pose.pose.position, pose.pose.orientation
    values = np.array([p.x, p.y, p.z, q.x, q.y, q.z, q.w])
    if not np.all(np.isfinite(values)):
        raise RequestError(f'{what} holds NaN or infinite values')
    norm = float(np.linalg.norm(values[3:]))
    if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
        raise RequestError(f'{what} orientation quaternion has norm {norm:.4f}, not 1')
    return pose_to_matrix(pose.pose)


def target_pulley_position(goal: PoseStamped, frame: str, board_normal: np.ndarray
                           ) -> np.ndarray:
    """The target pulley's centre (base frame) of a request's goal, whose axis must be the
    board normal within MAX_AXIS_TILT."""
    base_T_pulley = pose_matrix(goal, frame, 'goal (target pulley pose)')
    tilt = float(np.arccos(np.clip(abs(base_T_pulley[:3, 2] @ board_normal), -1.0, 1.0)))
    if tilt > MAX_AXIS_TILT:
        raise RequestError(f'goal pulley axis is tilted {np.degrees(tilt):.1f} deg from the '
                           f'board normal (at most {np.degrees(MAX_AXIS_TILT):.0f})')
    return base_T_pulley[:3, 3]


def start_configuration(start: PoseStamped, joint_states: JointStateMonitor,
                        kinematics: Kinematics) -> np.ndarray:
    """The joint configuration to start from: the robot's current one for an empty start
    frame, else the IK solution of the start pose (seeded from the current one once a request
    without a start has subscribed the node to /joint_states, else from home)."""
    robot = kinematics.config
    if not start.header.frame_id:
        try:
            return joint_states.current(JOINT_STATE_MAX_AGE, wait=FIRST_JOINT_STATE_WAIT)
        except LookupError as error:
            raise RequestError(f'no start pose given and {error}') from None
    base_T_start = pose_matrix(start, robot.base_frame, 'start pose')
    seed = joint_states.q if joint_states.q is not None else robot.home
    result = kinematics.solve_ik(base_T_start, seed, options=IkOptions(restarts=8))
    if not result.success:
        raise RequestError(f"start pose is out of the robot's reach: {result.message}")
    return result.q
