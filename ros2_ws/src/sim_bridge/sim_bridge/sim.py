"""Node `sim`: the PyBullet world behind the UR ROS 2 driver's topics.

Subscribes `/forward_position_controller/commands` (std_msgs/Float64MultiArray, six joint
positions in driver order) and publishes `/joint_states` at the physics rate. The physics
runs on a dedicated thread paced to the wall clock with a monotonic schedule (real-time
mode), so the graph sees what it would see from a real UR10e.
"""

from __future__ import annotations

import threading
import time

import numpy as np
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from belt_description.ros_helpers import COMMAND_QOS, STATE_PUBLISHER_QOS, run_node
from sim_bridge.world import SimWorld

COMMAND_TOPIC = '/forward_position_controller/commands'
JOINT_STATE_TOPIC = '/joint_states'


class SimNode(Node):

    def __init__(self) -> None:
        super().__init__('sim')
        self.declare_parameter('rate_hz', 500.0, ParameterDescriptor(
            description='physics and /joint_states rate (Hz); the UR10e RTDE rate is 500',
            read_only=True,
            floating_point_range=[FloatingPointRange(from_value=100.0, to_value=2000.0)]))
        self.declare_parameter('gui', False, ParameterDescriptor(
            description='open the PyBullet GUI (needs a display)', read_only=True))
        rate_hz = self.get_parameter('rate_hz').value
        self.world = SimWorld(timestep=1.0 / rate_hz, gui=self.get_parameter('gui').value)
        self.joint_names = list(self.world.robot_config.joint_names)
        self._lower = self.world.robot_config.urdf_limits.lower
        self._upper = self.world.robot_config.urdf_limits.upper

        self.joint_state_publisher = self.create_publisher(JointState, JOINT_STATE_TOPIC,
                                                           STATE_PUBLISHER_QOS)
        self.create_subscription(Float64MultiArray, COMMAND_TOPIC, self._on_command,
                                 COMMAND_QOS)
        self._lock = threading.Lock()
        self._pending_command: np.ndarray | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name='physics', daemon=True)
        self._thread.start()
        self.get_logger().info(f'simulating the UR10e at {rate_hz:.0f} Hz (real time)')

    def _on_command(self, message: Float64MultiArray) -> None:
        command = np.asarray(message.data, dtype=float)
        if command.shape != (len(self.joint_names),) or not np.all(np.isfinite(command)):
            self.get_logger().warn(
                f'ignoring command {list(message.data)}: needs {len(self.joint_names)} '
                'finite joint positions', throttle_duration_sec=1.0)
            return
        if np.any(command < self._lower) or np.any(command > self._upper):
            self.get_logger().warn(f'ignoring command outside the joint limits: {command}',
                                   throttle_duration_sec=1.0)
            return
        with self._lock:
            self._pending_command = command

    def _run(self) -> None:
        period = self.world.timestep
        next_tick = time.monotonic()
        message = JointState(name=self.joint_names)
        while not self._stop.is_set():
            with self._lock:
                command, self._pending_command = self._pending_command, None
            if command is not None:
                self.world.command(command)
            self.world.step()
            reading = self.world.joints()
            message.header.stamp = self.get_clock().now().to_msg()
            message.position = reading.position.tolist()
            message.velocity = reading.velocity.tolist()
            message.effort = reading.effort.tolist()
            self.joint_state_publisher.publish(message)
            next_tick += period
            delay = next_tick - time.monotonic()
            if delay > 0.0:
                time.sleep(delay)
            elif delay < -0.1:
                next_tick = time.monotonic()  # fell far behind (e.g. suspended): resync

    def destroy_node(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.world.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return run_node(SimNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
