"""Node `hybrid_controller`: follows a time-parametrised joint reference at 500 Hz.

This is the controller's position-tracking core: a dedicated thread on a monotonic 500 Hz
schedule (never an executor timer) samples the reference and sends joint position
commands to the UR ROS 2 driver's `/forward_position_controller/commands`, with every
command step limited by the joint velocity limits. It holds (sends nothing new) while
`/joint_states` is stale. It publishes the gripper pose from forward kinematics and loop
diagnostics. The compliant force axes of the hybrid law arrive with the control law.
"""

from __future__ import annotations

import threading
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from belt_description.joint_path import JointPath
from belt_description.kinematics import Kinematics
from belt_description.messages import joint_path_from_message, matrix_to_pose
from belt_description.ros_helpers import (COMMAND_QOS, LATCHED_QOS, STATE_PUBLISHER_QOS,
                                          STATE_SUBSCRIBER_QOS, run_node)

COMMAND_TOPIC = '/forward_position_controller/commands'


class HybridControllerNode(Node):

    def __init__(self) -> None:
        super().__init__('hybrid_controller')
        self.declare_parameter('rate_hz', 500.0, ParameterDescriptor(
            description='control loop rate (Hz)', read_only=True,
            floating_point_range=[FloatingPointRange(from_value=50.0, to_value=1000.0)]))
        self.declare_parameter('joint_state_timeout', 0.01, ParameterDescriptor(
            description='hold when /joint_states is older than this (s)',
            floating_point_range=[FloatingPointRange(from_value=0.002, to_value=1.0)]))
        self.declare_parameter('reference_topic', '/planner/trajectory', ParameterDescriptor(
            description='trajectory_msgs/JointTrajectory to follow', read_only=True))
        self.kinematics = Kinematics()
        self.joint_names = self.kinematics.config.joint_names
        self.velocity_limits = self.kinematics.config.urdf_limits.velocity
        self.period = 1.0 / self.get_parameter('rate_hz').value
        # Read on every 500 Hz tick, so kept in an attribute rather than looked up each time.
        self._joint_state_timeout = self.get_parameter('joint_state_timeout').value
        self.add_post_set_parameters_callback(self._on_parameters_set)

        self.command_publisher = self.create_publisher(Float64MultiArray, COMMAND_TOPIC,
                                                       COMMAND_QOS)
        self.tool_pose_publisher = self.create_publisher(PoseStamped, '~/tool_pose',
                                                         STATE_PUBLISHER_QOS)
        self.diagnostics_publisher = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(JointState, '/joint_states', self._on_joint_state,
                                 STATE_SUBSCRIBER_QOS)
        self.create_subscription(JointTrajectory, self.get_parameter('reference_topic').value,
                                 self._on_reference, LATCHED_QOS)

        self._lock = threading.Lock()
        self._measured: np.ndarray | None = None
        self._measured_at = -np.inf      # monotonic receipt time of the last joint state
        self._reference: JointPath | None = None
        self._reference_start = 0.0
        self._state = 'waiting for /joint_states'
        self._loop_stats = {'ticks': 0, 'overruns': 0, 'worst_jitter': 0.0}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name='control_loop', daemon=True)
        self._thread.start()
        self.create_timer(1.0, self._publish_diagnostics)

    def _on_parameters_set(self, parameters) -> None:
        for parameter in parameters:
            if parameter.name == 'joint_state_timeout':
                self._joint_state_timeout = parameter.value

    def _on_joint_state(self, message: JointState) -> None:
        try:
            order = [list(message.name).index(name) for name in self.joint_names]
            q = np.array([message.position[index] for index in order], dtype=float)
        except (ValueError, IndexError):
            self.get_logger().warn('ignoring /joint_states without the six robot joints',
                                   throttle_duration_sec=1.0)
            return
        if not np.all(np.isfinite(q)):
            self.get_logger().warn('ignoring /joint_states with NaN', throttle_duration_sec=1.0)
            return
        with self._lock:
            self._measured, self._measured_at = q, time.monotonic()

    def _on_reference(self, message: JointTrajectory) -> None:
        try:
            reference = joint_path_from_message(message, self.joint_names)
        except ValueError as error:
            self.get_logger().error(f'rejecting reference: {error}')
            return
        with self._lock:
            self._reference, self._reference_start = reference, time.monotonic()
        self.get_logger().info(f'following a reference of {len(reference.times)} points, '
                               f'{reference.duration:.2f} s')

    def _run(self) -> None:
        command: np.ndarray | None = None
        next_tick = time.monotonic()
        pose_message = PoseStamped()
        pose_message.header.frame_id = self.kinematics.config.base_frame
        while not self._stop.is_set():
            now = time.monotonic()
            with self._lock:
                measured, measured_at = self._measured, self._measured_at
                reference, reference_start = self._reference, self._reference_start
            timeout = self._joint_state_timeout
            if measured is None:
                self._state = 'waiting for /joint_states'
            elif now - measured_at > timeout:
                self._state = f'holding: /joint_states older than {timeout * 1e3:.0f} ms'
            else:
                if command is None:
                    command = measured.copy()  # start from where the arm is
                if reference is not None:
                    target = reference.sample(now - reference_start)
                    done = now - reference_start >= reference.duration
                    self._state = 'holding the reference end' if done else 'tracking'
                    max_step = self.velocity_limits * self.period
                    command = command + np.clip(target - command, -max_step, max_step)
                    self.command_publisher.publish(Float64MultiArray(data=command.tolist()))
                else:
                    self._state = 'idle: no reference'
                pose_message.header.stamp = self.get_clock().now().to_msg()
                pose_message.pose = matrix_to_pose(self.kinematics.frame_pose(measured))
                self.tool_pose_publisher.publish(pose_message)
            self._pace(next_tick)
            next_tick += self.period
            if time.monotonic() - next_tick > 0.1:
                next_tick = time.monotonic()  # fell far behind: resync rather than burst

    def _pace(self, tick: float) -> None:
        stats = self._loop_stats
        stats['ticks'] += 1
        jitter = time.monotonic() - tick
        stats['worst_jitter'] = max(stats['worst_jitter'], jitter)
        if jitter > self.period:
            stats['overruns'] += 1
        delay = tick + self.period - time.monotonic()
        if delay > 0.0:
            time.sleep(delay)

    def _publish_diagnostics(self) -> None:
        stats, self._loop_stats = self._loop_stats, {'ticks': 0, 'overruns': 0,
                                                     'worst_jitter': 0.0}
        level = DiagnosticStatus.OK if self._state in ('tracking', 'holding the reference end',
                                                       'idle: no reference') \
            else DiagnosticStatus.WARN
        status = DiagnosticStatus(level=level, name='hybrid_controller: loop',
                                  message=self._state, values=[
                                      KeyValue(key='rate_hz', value=str(stats['ticks'])),
                                      KeyValue(key='overruns', value=str(stats['overruns'])),
                                      KeyValue(key='worst_jitter_ms',
                                               value=f"{stats['worst_jitter'] * 1e3:.3f}")])
        message = DiagnosticArray(status=[status])
        message.header.stamp = self.get_clock().now().to_msg()
        self.diagnostics_publisher.publish(message)

    def destroy_node(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return run_node(HybridControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
