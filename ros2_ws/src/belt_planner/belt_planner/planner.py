"""Node `planner`: belt-force-constrained offline paths as a service, and batches of them.

`~/plan` (nav_msgs/srv/GetPlan): `start` is the gripper pose to start from (an empty
frame_id means the robot's current configuration from /joint_states); `goal` is the
target pulley's pose (its groove centre, in the robot base frame), which may differ from
the task board's by a few millimetres. The response is the gripper path, each pose stamped
with its time along the path; an empty path means no plan, and the log says why in one
line. A successful plan is also published latched: `~/trajectory`
(trajectory_msgs/JointTrajectory, what hybrid_controller follows), `~/path`
(nav_msgs/Path) and `~/forces` (std_msgs/Float64MultiArray, predicted belt force per
timestep), with its diagnostics on /diagnostics.

`~/generate` (std_srvs/Trigger) plans a batch (`batch.*` parameters) from the current
configuration into a new bag under `batch.output_dir`, in worker processes, while
`~/plan` keeps answering.

Every setting of config/planner.yaml is a parameter with the same dotted name and range.
"""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path as PathMessage
from nav_msgs.srv import GetPlan
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from belt_description.bags import BagError
from belt_description.config import ConfigError
from belt_description.kinematics import IkOptions
from belt_description.messages import joint_path_to_message, path_message, pose_to_matrix
from belt_description.ros_helpers import (FIRST_JOINT_STATE_WAIT, LATCHED_QOS, JointStateMonitor,
                                         current_settings, declare_settings, run_node)
from belt_planner.batch import forces_message, generate_batch
from belt_planner.offline_planner import OfflinePlanner
from belt_planner.planner_config import (SETTINGS, PlannerConfig, build_config,
                                         default_config_path, read_settings)
from belt_planner.problem import PlanningError

# The target pulley's axis must be the board normal, as the belt model assumes.
MAX_AXIS_TILT = np.radians(5.0)
QUATERNION_NORM_TOLERANCE = 1e-3
# A /joint_states sample older than this is not the robot's current configuration.
JOINT_STATE_MAX_AGE = 1.0  # s


class PlannerNode(Node):

    def __init__(self) -> None:
        super().__init__('planner')
        self.declare_parameter('config_file', str(default_config_path()), ParameterDescriptor(
            description='planner YAML whose values are the defaults of every setting',
            read_only=True))
        settings, self._waypoints = read_settings(self.get_parameter('config_file').value)
        declare_settings(self, SETTINGS, settings)
        self.planner = OfflinePlanner(self._config())  # refuses inconsistent settings
        self.robot = self.planner.kinematics.config
        self._batch_lock = threading.Lock()
        # Its own callback group: a plan request waits for the first state while it arrives.
        self.joint_states = JointStateMonitor(self, self.robot.joint_names,
                                              MutuallyExclusiveCallbackGroup())
        self.trajectory_publisher = self.create_publisher(JointTrajectory, '~/trajectory',
                                                          LATCHED_QOS)
        self.path_publisher = self.create_publisher(PathMessage, '~/path', LATCHED_QOS)
        self.forces_publisher = self.create_publisher(Float64MultiArray, '~/forces',
                                                      LATCHED_QOS)
        self.diagnostics_publisher = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_service(GetPlan, '~/plan', self._on_plan,
                            callback_group=MutuallyExclusiveCallbackGroup())
        self.create_service(Trigger, '~/generate', self._on_generate,
                            callback_group=MutuallyExclusiveCallbackGroup())
        self.get_logger().info(f'ready: {len(self._waypoints)} waypoints, force band '
                               f'[{self.planner.config.force_lower}, '
                               f'{self.planner.config.force_upper}] N')

    def _config(self) -> PlannerConfig:
        return build_config(current_settings(self, SETTINGS), self._waypoints,
                            'planner parameters')

    def _current_configuration(self) -> np.ndarray:
        try:
            return self.joint_states.current(JOINT_STATE_MAX_AGE, wait=FIRST_JOINT_STATE_WAIT)
        except LookupError as error:
            raise PlanningError(f'no start pose given and {error}') from None

    def _start_configuration(self, start: PoseStamped) -> np.ndarray:
        if not start.header.frame_id:
            return self._current_configuration()
        base_T_start = self._pose_matrix(start, 'start')
        seed = self.joint_states.q if self.joint_states.q is not None else self.robot.home
        result = self.planner.kinematics.solve_ik(base_T_start, seed,
                                                  options=IkOptions(restarts=8))
        if not result.success:
            raise PlanningError(f'start pose is unreachable: {result.message}')
        return result.q

    def _pose_matrix(self, pose: PoseStamped, what: str) -> np.ndarray:
        if pose.header.frame_id != self.robot.base_frame:
            raise PlanningError(f'{what} pose must be in frame {self.robot.base_frame!r}, '
                                f'got {pose.header.frame_id!r}')
        p, q = pose.pose.position, pose.pose.orientation
        values = np.array([p.x, p.y, p.z, q.x, q.y, q.z, q.w])
        if not np.all(np.isfinite(values)):
            raise PlanningError(f'{what} pose holds NaN or infinite values')
        norm = float(np.linalg.norm(values[3:]))
        if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
            raise PlanningError(f'{what} orientation quaternion has norm {norm:.4f}, not 1')
        return pose_to_matrix(pose.pose)

    def _target_pulley(self, goal: PoseStamped) -> np.ndarray:
        base_T_pulley = self._pose_matrix(goal, 'goal')
        board_axis = self.planner.board.base_T_board[:3, 2]
        tilt = float(np.arccos(np.clip(abs(base_T_pulley[:3, 2] @ board_axis), -1.0, 1.0)))
        if tilt > MAX_AXIS_TILT:
            raise PlanningError(f'goal pulley axis is tilted {np.degrees(tilt):.1f} deg from '
                                f'the board normal (at most {np.degrees(MAX_AXIS_TILT):.0f})')
        return base_T_pulley[:3, 3]

    def _on_plan(self, request: GetPlan.Request, response: GetPlan.Response):
        try:
            self.planner.config = self._config()
            q_start = self._start_configuration(request.start)
            plan = self.planner.plan(q_start, self._target_pulley(request.goal))
        except (PlanningError, ConfigError) as error:
            self.get_logger().error(f'plan refused: {error}')
            return response  # an empty path means no plan
        self._publish_diagnostics(plan.diagnostics())
        if not plan.success:
            self.get_logger().error(f'plan failed: {plan.message}')
            return response
        stamp_ns = self.get_clock().now().nanoseconds
        response.plan = path_message(plan.gripper_poses, plan.path.times,
                                     self.robot.base_frame, stamp_ns)
        trajectory = joint_path_to_message(plan.path, self.robot.joint_names)
        trajectory.header = response.plan.header
        self.trajectory_publisher.publish(trajectory)
        self.path_publisher.publish(response.plan)
        self.forces_publisher.publish(forces_message(plan.forces))
        self.get_logger().info(plan.message)
        return response

    def _publish_diagnostics(self, diagnostics: dict) -> None:
        status = DiagnosticStatus(
            name='planner: last plan', hardware_id='belt_planner',
            level=DiagnosticStatus.OK if diagnostics['success'] else DiagnosticStatus.ERROR,
            message=diagnostics['message'])
        status.values = [KeyValue(key=key, value=json.dumps(value))
                         for key, value in diagnostics.items() if key != 'message']
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self.diagnostics_publisher.publish(array)

    def _on_generate(self, request: Trigger.Request, response: Trigger.Response):
        if not self._batch_lock.acquire(blocking=False):
            response.message = 'a batch is already being generated'
            return response
        try:
            config = self._config()
            q_start = self._current_configuration()
            output = (Path(config.batch.output_dir).expanduser()
                      / time.strftime('offline_paths_%Y%m%d_%H%M%S'))
            self.get_logger().info(f'generating {config.batch.count} paths into {output}')

            def progress(done: int, written: int, total: int) -> None:
                if done % 10 == 0 or done == total:
                    self.get_logger().info(f'batch: {done}/{total} planned, {written} written')

            output.parent.mkdir(parents=True, exist_ok=True)
            summary = generate_batch(config, q_start, output, progress=progress)
        except (PlanningError, ConfigError, BagError, OSError) as error:
            response.message = f'batch refused: {error}'
            self.get_logger().error(response.message)
            return response
        finally:
            self._batch_lock.release()
        response.success = summary.written > 0
        response.message = json.dumps({'bag': str(summary.bag), 'requested': summary.requested,
                                       'written': summary.written,
                                       'failed': sorted(summary.failures),
                                       'wall_time_s': round(summary.wall_time, 2)})
        self.get_logger().info(f'batch done: {response.message}')
        return response


def main(args: list[str] | None = None) -> int:
    return run_node(PlannerNode, args, threads=3)


if __name__ == '__main__':
    raise SystemExit(main())
