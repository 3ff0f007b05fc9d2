"""Node `planner`: belt-force-constrained offline paths as a service, and batches of them.

`~/plan` (nav_msgs/srv/GetPlan): `start` is the gripper pose to start from (an empty
frame_id means the robot's current configuration from /joint_states); `goal` is the
target pulley's pose (its groove centre, in the robot base frame), which may differ from
the task board's by up to 20 mm in the plate plane: the seating via points, the waypoints,
move with it. The response is the gripper path through them, each pose stamped with its
time along the path; an empty path means no plan, and the log and /diagnostics say why in
one line: a request the feasibility checks refuse (`cause` names the check, e.g.
`goal_force`) is answered at once, before any solving. A successful plan is also
published latched: `~/trajectory`
(trajectory_msgs/JointTrajectory, what hybrid_controller follows), `~/path`
(nav_msgs/Path) and `~/forces` (std_msgs/Float64MultiArray, predicted belt force per
timestep), with its diagnostics on /diagnostics.

`~/generate` (std_srvs/Trigger) plans a batch (`batch.*` parameters) from the current
configuration (or home, `batch.start`) into a new bag under `batch.output_dir`, in worker
processes, while `~/plan` keeps answering.

Parameters: every one of the node's schema, parameters/planner.yaml (docs/PARAMETERS.md),
with its range and description; the installed config/planner.yaml holds the defaults.
"""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Path as PathMessage
from nav_msgs.srv import GetPlan
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from belt_common.answering_node import AnsweringNode
from belt_common.bags import BagError
from belt_common.joint_states import FIRST_JOINT_STATE_WAIT, JointStateMonitor
from belt_common.messages import joint_path_to_message, path_message
from belt_common.node_main import run_node
from belt_common.parameters import NodeParameters
from belt_common.plan_requests import (
    JOINT_STATE_MAX_AGE,
    RequestError,
    start_configuration,
    target_pulley_position,
)
from belt_common.qos import LATCHED_QOS
from belt_description.config import ConfigError
from belt_planner.batch import forces_message, generate_batch
from belt_planner.offline_planner import OfflinePlanner
from belt_planner.planner_config import NODE, PACKAGE, checked
from belt_planner.problem import PlanningError


class PlannerNode(AnsweringNode):

    def __init__(self) -> None:
        super().__init__(NODE)
        # A change of a parameter takes effect with the next request, which reads the
        # configuration once, at its start.
        self.parameters = NodeParameters(self, PACKAGE, NODE, checked)
        self.planner = OfflinePlanner(self.parameters.config)  # refuses inconsistent settings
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
        config = self.planner.config
        self.get_logger().info(f'ready: {len(self.planner.board.seating_motion.via) - 1} '
                               f'waypoints (the seating via points), force band '
                               f'[{config.force.lower}, {config.force.upper}] N')

    def _on_plan(self, request: GetPlan.Request, response: GetPlan.Response):
        started = time.perf_counter()
        try:
            self.planner.config = self.parameters.config
            q_start = start_configuration(request.start, self.joint_states,
                                          self.planner.kinematics)
            base_p_pulley = target_pulley_position(request.goal, self.robot.base_frame,
                                                   self.planner.board.base_T_board[:3, 2])
            plan = self.planner.plan(q_start, base_p_pulley)
        except (PlanningError, RequestError, ConfigError) as error:
            cause = getattr(error, 'cause', 'request')
            elapsed_ms = (time.perf_counter() - started) * 1e3
            self.get_logger().error(f'plan refused ({cause}, {elapsed_ms:.1f} ms): {error}')
            self._publish_diagnostics({'success': False, 'message': f'refused: {error}',
                                       'cause': cause, 'refused_after_ms': elapsed_ms})
            return response  # an empty path means no plan
        self._publish_diagnostics(plan.diagnostics())
        if not plan.success:
            self.get_logger().error(f'plan failed (solve): {plan.message}')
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
            config = self.parameters.config
            q_start = (self.robot.home if config.batch.start == 'home'
                       else self.joint_states.current(JOINT_STATE_MAX_AGE,
                                                      wait=FIRST_JOINT_STATE_WAIT))
            output = (Path(config.batch.output_dir).expanduser()
                      / time.strftime('offline_paths_%Y%m%d_%H%M%S'))
            self.get_logger().info(f'generating {config.batch.count} paths into {output}')

            def progress(done: int, written: int, total: int) -> None:
                if done % 10 == 0 or done == total:
                    self.get_logger().info(f'batch: {done}/{total} planned, {written} written')

            output.parent.mkdir(parents=True, exist_ok=True)
            summary = generate_batch(config, q_start, output, progress=progress)
        except (PlanningError, ConfigError, BagError, LookupError, OSError) as error:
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
