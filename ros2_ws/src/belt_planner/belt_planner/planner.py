"""Node `planner`: the plan service `~/plan` (nav_msgs/srv/GetPlan).

Request: `start` (an empty frame_id means the current pose from /joint_states) and `goal`,
the gripper pose in the robot base frame. The planner solves IK for the goal and returns
the gripper path of the joint-space straight line timed within the velocity limits: the
initial trajectory a TrajOpt-style optimiser starts from. The same plan is published
latched as `~/trajectory` (trajectory_msgs/JointTrajectory, what hybrid_controller
follows) and `~/path` (nav_msgs/Path).
"""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from nav_msgs.srv import GetPlan
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from belt_description.joint_path import JointPath
from belt_description.kinematics import IkOptions, Kinematics
from belt_description.messages import joint_path_to_message, matrix_to_pose, pose_to_matrix
from belt_description.ros_helpers import LATCHED_QOS, STATE_SUBSCRIBER_QOS, run_node


class PlannerNode(Node):

    def __init__(self) -> None:
        super().__init__('planner')
        self.declare_parameter('timesteps', 50, ParameterDescriptor(
            description='joint-space waypoints per plan',
            integer_range=[IntegerRange(from_value=2, to_value=1000, step=1)]))
        self.declare_parameter('velocity_scale', 0.2, ParameterDescriptor(
            description='fraction of the joint velocity limits the plan may use',
            floating_point_range=[FloatingPointRange(from_value=0.01, to_value=1.0)]))
        self.kinematics = Kinematics()
        self.config = self.kinematics.config
        self._current_q: np.ndarray | None = None
        self.create_subscription(JointState, '/joint_states', self._on_joint_state,
                                 STATE_SUBSCRIBER_QOS)
        self.trajectory_publisher = self.create_publisher(JointTrajectory, '~/trajectory',
                                                          LATCHED_QOS)
        self.path_publisher = self.create_publisher(Path, '~/path', LATCHED_QOS)
        self.create_service(GetPlan, '~/plan', self._on_plan)

    def _on_joint_state(self, message: JointState) -> None:
        try:
            self._current_q = np.array([message.position[list(message.name).index(name)]
                                        for name in self.config.joint_names])
        except (ValueError, IndexError):
            pass

    def _start_configuration(self, start: PoseStamped) -> np.ndarray | str:
        if not start.header.frame_id:
            if self._current_q is None:
                return 'no start pose given and no /joint_states received yet'
            return self._current_q.copy()
        seed = self._current_q if self._current_q is not None else self.config.home
        return self._solve(start, seed, 'start')

    def _solve(self, pose: PoseStamped, seed: np.ndarray, what: str) -> np.ndarray | str:
        if pose.header.frame_id != self.config.base_frame:
            return (f'{what} pose must be in frame {self.config.base_frame!r}, '
                    f'got {pose.header.frame_id!r}')
        target = pose_to_matrix(pose.pose)
        if not np.all(np.isfinite(target)):
            return f'{what} pose holds NaN or infinite values'
        result = self.kinematics.solve_ik(target, seed, options=IkOptions(restarts=8))
        if not result.success:
            return f'{what} pose is unreachable: {result.message}'
        return result.q

    def _on_plan(self, request: GetPlan.Request, response: GetPlan.Response):
        start = self._start_configuration(request.start)
        goal = self._solve(request.goal, start, 'goal') if not isinstance(start, str) else start
        if isinstance(goal, str):
            self.get_logger().error(f'plan refused: {goal}')
            return response  # an empty path means no plan
        path = JointPath.interpolate(start, goal, self.config.urdf_limits.velocity,
                                     self.get_parameter('velocity_scale').value,
                                     self.get_parameter('timesteps').value)
        stamp = self.get_clock().now().to_msg()
        response.plan.header.frame_id = self.config.base_frame
        response.plan.header.stamp = stamp
        for q in path.positions:
            pose = PoseStamped(pose=matrix_to_pose(self.kinematics.frame_pose(q)))
            pose.header = response.plan.header
            response.plan.poses.append(pose)
        trajectory = joint_path_to_message(path, self.config.joint_names)
        trajectory.header.stamp = stamp
        self.trajectory_publisher.publish(trajectory)
        self.path_publisher.publish(response.plan)
        self.get_logger().info(f'planned {len(path.times)} waypoints over '
                               f'{path.duration:.2f} s')
        return response


def main(args: list[str] | None = None) -> int:
    return run_node(PlannerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
