"""Node `policy_server`: reference paths from a trained behaviour-cloning policy.

`~/generate_path` (nav_msgs/srv/GetPlan): `goal` is the target pulley's pose (its groove
centre) in base_link, whose position is the origin of the policy's state; `start` with an
empty frame_id means the current tool pose (forward kinematics of the last /joint_states,
at most 1 s old), else a gripper_tcp pose in base_link to start from. The policy is rolled
out, smoothed, timed and converted to joints (bc_policy.rollout); the response is the
gripper path with each pose stamped at its time, and the same path is published latched
on `~/path` (nav_msgs/Path) and as `~/trajectory` (trajectory_msgs/JointTrajectory, what
hybrid_controller follows). An empty path means no path, and the log says why in one line:
no policy loaded, a goal with NaN, a start out of the policy's region or the robot's
reach, a rollout that does not converge. /diagnostics says whether a policy is loaded.

Parameter `policy_path` (read-only): the checkpoint; empty serves no policy, so a graph can
be brought up before training. A checkpoint that cannot be loaded stops the node at start
with one line naming the file and the problem (exit code 2).
"""

from __future__ import annotations

import json
import time

import numpy as np
import torch
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path as PathMessage
from nav_msgs.srv import GetPlan
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.node import Node
from trajectory_msgs.msg import JointTrajectory

from belt_description.kinematics import IkOptions, Kinematics
from belt_description.messages import joint_path_to_message, path_message, pose_to_matrix
from belt_description.ros_helpers import (FIRST_JOINT_STATE_WAIT, LATCHED_QOS, JointStateMonitor,
                                         run_node)
from bc_policy.model import Policy
from bc_policy.rollout import PathGenerationError, generate

# A /joint_states sample older than this is not the robot's current configuration.
JOINT_STATE_MAX_AGE = 1.0  # s
QUATERNION_NORM_TOLERANCE = 1e-3


def pose_in_frame(pose: PoseStamped, frame: str, what: str) -> np.ndarray:
    """base_T_pose of a request pose; PathGenerationError if it is not usable."""
    if pose.header.frame_id != frame:
        raise PathGenerationError(f'{what} must be in frame {frame!r}, got '
                                  f'{pose.header.frame_id!r}')
    p, q = pose.pose.position, pose.pose.orientation
    values = np.array([p.x, p.y, p.z, q.x, q.y, q.z, q.w])
    if not np.all(np.isfinite(values)):
        raise PathGenerationError(f'{what} holds NaN or infinite values')
    if abs(np.linalg.norm(values[3:]) - 1.0) > QUATERNION_NORM_TOLERANCE:
        raise PathGenerationError(f'{what} orientation is not a unit quaternion (norm '
                                  f'{np.linalg.norm(values[3:]):.4f})')
    return pose_to_matrix(pose.pose)


class PolicyServerNode(Node):

    def __init__(self) -> None:
        super().__init__('policy_server')
        self.declare_parameter('policy_path', '', ParameterDescriptor(
            description='policy checkpoint (.safetensors from `train`); empty: serve no '
                        'policy', read_only=True))
        policy_path = self.get_parameter('policy_path').value
        # Inference is a batch of one; more threads only contend with the other nodes.
        torch.set_num_threads(1)
        self.policy = Policy.load(policy_path) if policy_path else None  # CheckpointError
        self.kinematics = Kinematics()
        self.robot = self.kinematics.config
        self._status = (f'policy loaded: {policy_path}' if self.policy
                        else 'no policy loaded (parameter policy_path is empty)')
        self._last_request = 'none yet'
        # Its own callback group: a request waits for the first state while it arrives.
        self.joint_states = JointStateMonitor(self, self.robot.joint_names,
                                              MutuallyExclusiveCallbackGroup())
        self.path_publisher = self.create_publisher(PathMessage, '~/path', LATCHED_QOS)
        self.trajectory_publisher = self.create_publisher(JointTrajectory, '~/trajectory',
                                                          LATCHED_QOS)
        self.diagnostics_publisher = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_service(GetPlan, '~/generate_path', self._on_generate_path,
                            callback_group=MutuallyExclusiveCallbackGroup())
        self.create_timer(1.0, self._publish_diagnostics)
        self.get_logger().info(self._status)

    def _start(self, start: PoseStamped) -> tuple[np.ndarray, np.ndarray]:
        """(base_T_start, IK seed) for the request's start."""
        if not start.header.frame_id:
            try:
                q = self.joint_states.current(JOINT_STATE_MAX_AGE, wait=FIRST_JOINT_STATE_WAIT)
            except LookupError as error:
                raise PathGenerationError(f'no start pose given and {error}') from None
            return self.kinematics.frame_pose(q), q
        base_T_start = pose_in_frame(start, self.robot.base_frame, 'start pose')
        seed = self.joint_states.q if self.joint_states.q is not None else self.robot.home
        result = self.kinematics.solve_ik(base_T_start, seed, options=IkOptions(restarts=8))
        if not result.success:
            raise PathGenerationError(f'start pose is out of the robot\'s reach: '
                                      f'{result.message}')
        return base_T_start, result.q

    def _on_generate_path(self, request: GetPlan.Request, response: GetPlan.Response):
        if self.policy is None:
            self._last_request = 'refused: no policy loaded'
            self.get_logger().error(f'cannot generate a path: {self._status}')
            return response
        started = time.perf_counter()
        try:
            base_p_pulley = pose_in_frame(request.goal, self.robot.base_frame,
                                          'goal (target pulley pose)')[:3, 3]
            base_T_start, q_seed = self._start(request.start)
            path, joint_path, result = generate(self.policy, base_T_start, base_p_pulley,
                                                self.kinematics, q_seed)
        except (PathGenerationError, ValueError, RuntimeError) as error:
            # RuntimeError: torch's, should a tensor ever be malformed; the node serves on.
            self._last_request = f'refused: {error}'
            self.get_logger().error(f'path refused: {error}')
            return response
        elapsed = time.perf_counter() - started
        stamp_ns = self.get_clock().now().nanoseconds
        response.plan = path_message(path.matrices(), path.times, self.robot.base_frame,
                                     stamp_ns)
        trajectory = joint_path_to_message(joint_path, self.robot.joint_names)
        trajectory.header = response.plan.header
        self.trajectory_publisher.publish(trajectory)
        self.path_publisher.publish(response.plan)
        length = float(path.arc_length()[-1])
        self._last_request = (f'{result.steps} policy steps, {len(path)} poses, '
                              f'{length * 1000:.0f} mm over {path.duration:.2f} s')
        self.get_logger().info(f'path generated in {elapsed * 1000:.1f} ms: '
                               f'{self._last_request}')
        return response

    def _publish_diagnostics(self) -> None:
        status = DiagnosticStatus(
            name='policy_server', hardware_id='bc_policy', message=self._status,
            level=DiagnosticStatus.OK if self.policy else DiagnosticStatus.WARN)
        status.values = [KeyValue(key='policy_loaded', value=str(self.policy is not None)),
                         KeyValue(key='last_request', value=self._last_request)]
        if self.policy:
            status.values += [KeyValue(key=key, value=json.dumps(value))
                              for key, value in self.policy.summary.items()
                              if not isinstance(value, list)]
        message = DiagnosticArray(status=[status])
        message.header.stamp = self.get_clock().now().to_msg()
        self.diagnostics_publisher.publish(message)


def main(args: list[str] | None = None) -> int:
    return run_node(PolicyServerNode, args, threads=2)


if __name__ == '__main__':
    raise SystemExit(main())
