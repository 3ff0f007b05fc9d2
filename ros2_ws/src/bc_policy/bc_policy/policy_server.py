"""Node `policy_server`: reference paths from a trained behaviour-cloning policy.

`~/generate_path` (nav_msgs/srv/GetPlan): `goal` is the target pulley's pose (its groove
centre) in base_link, whose position is the origin of the policy's state; `start` with an
empty frame_id means the current tool pose (forward kinematics of the last /joint_states,
at most 1 s old), else a gripper_tcp pose in base_link to start from. The policy is rolled
out, smoothed, timed and converted to joints (bc_policy.rollout); the response is the
gripper path with each pose stamped at its time, and the same path is published latched
on `~/path` (nav_msgs/Path) and as `~/trajectory` (trajectory_msgs/JointTrajectory, what
hybrid_controller follows). Every path is checked before it is served, as the planner's
are (belt_common.path_checks, on the board with its target pulley where the goal puts it):
joint limits, joint velocities within the rollout's `joint_velocity_scale`, the gripper no
faster than the task's seating speed, the tool within `verify.max_tilt` of straight down,
and the robot at least `verify.clearance` from the board and pulleys at every pose (and
never touching between them). An empty path means no path, and the log says why in one
line: no policy loaded, a goal with NaN, a start out of the policy's region or the robot's
reach, a rollout that does not converge, a path that fails a check (which, by how much,
where). /diagnostics says whether a policy is loaded.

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
from nav_msgs.msg import Path as PathMessage
from nav_msgs.srv import GetPlan
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from trajectory_msgs.msg import JointTrajectory

from bc_policy.model import Policy
from bc_policy.rollout import PathGenerationError, generate
from belt_common.answering_node import AnsweringNode
from belt_common.collision import build_collision_model
from belt_common.joint_states import JointStateMonitor
from belt_common.kinematics import Kinematics
from belt_common.messages import joint_path_to_message, path_message
from belt_common.node_main import run_node
from belt_common.parameters import NodeParameters
from belt_common.path_checks import PathBounds, check_path
from belt_common.plan_requests import start_configuration, target_pulley_position
from belt_common.qos import LATCHED_QOS
from belt_description.task_board import load_task_board

# Of the checks' bounds, as the planner's tolerances.
TILT_TOLERANCE = 0.005       # of the tilt's sine
CLEARANCE_TOLERANCE = 0.0005  # m


class PolicyServerNode(AnsweringNode):

    def __init__(self) -> None:
        super().__init__('policy_server')
        self.parameters = NodeParameters(self, 'bc_policy', 'policy_server')
        policy_path = self.parameters.config.policy_path
        # Inference is a batch of one; more threads only contend with the other nodes.
        torch.set_num_threads(1)
        self.policy = Policy.load(policy_path) if policy_path else None  # CheckpointError
        self.kinematics = Kinematics()
        self.robot = self.kinematics.config
        self.board = load_task_board()
        self.board_normal = self.board.base_T_board[:3, 2]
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

    def _on_generate_path(self, request: GetPlan.Request, response: GetPlan.Response):
        if self.policy is None:
            self._last_request = 'refused: no policy loaded'
            self.get_logger().error(f'cannot generate a path: {self._status}')
            return response
        started = time.perf_counter()
        try:
            base_p_pulley = target_pulley_position(request.goal, self.robot.base_frame,
                                                   self.board_normal)
            q_start = start_configuration(request.start, self.joint_states, self.kinematics)
            path, joint_path, result = generate(self.policy, self.kinematics.frame_pose(q_start),
                                                base_p_pulley, self.kinematics, q_start)
            self._check(joint_path, base_p_pulley)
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

    def _check(self, joint_path, base_p_pulley) -> None:
        """PathGenerationError naming every check the path fails."""
        config, board = self.parameters.config, self.board
        base_R_board = board.base_T_board[:3, :3]
        nominal = board.base_T_pulley(board.target)[:3, 3]
        offset = (base_R_board.T @ (base_p_pulley - nominal))[:2]
        board = board.with_target_offset(offset) if np.any(np.abs(offset) > 1e-9) else board
        bounds = PathBounds(velocity_scale=self.policy.config.rollout.joint_velocity_scale,
                            speed=board.seating_motion.speed,
                            max_tilt=config.verify.max_tilt,
                            clearance=config.verify.clearance,
                            tilt_tolerance=TILT_TOLERANCE,
                            clearance_tolerance=CLEARANCE_TOLERANCE)
        check = check_path(joint_path, self.kinematics,
                           build_collision_model(self.kinematics, board), base_R_board, bounds)
        if not check.passed:
            raise PathGenerationError('the learned path fails its checks: '
                                      + '; '.join(check.failures()))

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
