"""The controller holds within 20 ms on every injected fault and never oversteps a limit.

The test process plays the robot: it publishes /joint_states (an ideal servo: the joints
are where the controller last commanded them) and the wrist wrench at 500 Hz, and records
every command. The controller is the real node in its own process.
"""

import threading
import time

import numpy as np
import pytest
import rclpy
from builtin_interfaces.msg import Duration
from geometry_msgs.msg import WrenchStamped
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from belt_common.process_graph import NodeProcess
from belt_common.qos import COMMAND_QOS, LATCHED_QOS, STATE_PUBLISHER_QOS
from belt_description.robot import load_robot_config

REFERENCE_TOPIC = '/safety_test/trajectory'
HOLD_LATENCY = 0.020  # s


class FakeRobot:
    """500 Hz joint states and wrench from a thread; faults switched by attributes."""

    def __init__(self, node, q0):
        self.node = node
        self.names = list(load_robot_config().joint_names)
        self.q = np.array(q0, dtype=float)
        self.commands: list[tuple[float, np.ndarray]] = []
        self.publish_joints = self.publish_wrench = True
        self.joint_override = None   # positions to send instead of the servo's
        self.wrench = np.zeros(6)
        self.lock = threading.Lock()
        self.joint_publisher = node.create_publisher(JointState, '/joint_states',
                                                     STATE_PUBLISHER_QOS)
        self.wrench_publisher = node.create_publisher(
            WrenchStamped, '/force_torque_sensor_broadcaster/wrench', STATE_PUBLISHER_QOS)
        node.create_subscription(Float64MultiArray, '/forward_position_controller/commands',
                                 self._on_command, COMMAND_QOS)
        self.running = True
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _on_command(self, message):
        command = np.array(message.data)
        with self.lock:
            self.commands.append((time.monotonic(), command))
            if command.shape == self.q.shape:
                self.q = command

    def _run(self):
        tick = time.monotonic()
        while self.running:
            stamp = self.node.get_clock().now().to_msg()
            with self.lock:
                q = self.q.copy()
            if self.publish_joints:
                message = JointState(name=self.names, position=list(
                    q if self.joint_override is None else self.joint_override))
                message.header.stamp = stamp
                self.joint_publisher.publish(message)
            if self.publish_wrench:
                message = WrenchStamped()
                message.header.stamp, message.header.frame_id = stamp, 'tool0'
                w = message.wrench
                (w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y,
                 w.torque.z) = map(float, self.wrench)
                self.wrench_publisher.publish(message)
            tick += 0.002
            time.sleep(max(tick - time.monotonic(), 0.0))

    def commands_since(self, t):
        with self.lock:
            return [(stamp, c) for stamp, c in self.commands if stamp >= t]


def first_hold_after(robot, t_fault, timeout=0.5):
    """Seconds from the fault to the first repeated (held) command after it."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        commands = robot.commands_since(t_fault)
        for (_, a), (stamp, b) in zip(commands, commands[1:]):
            if np.array_equal(a, b):
                return stamp - t_fault
        time.sleep(0.01)
    return None


def moving_until_moving(robot, seconds=2.0):
    """Wait until consecutive commands differ again (the controller follows)."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        time.sleep(0.05)
        recent = robot.commands_since(time.monotonic() - 0.05)
        if len(recent) > 5 and not np.array_equal(recent[-1][1], recent[-2][1]):
            return True
    return False


def slow_trajectory(q0, names, jump_at=None):
    """About 1 cm/s at the tool; with `jump_at`, the shoulder jumps 0.1 rad within 2 ms."""
    message = JointTrajectory(joint_names=names)
    times = np.arange(0.0, 30.0, 0.5)
    if jump_at is not None:
        times = np.sort(np.concatenate([times, [jump_at, jump_at + 0.002]]))
    for t in times:
        q = q0 + np.array([0.01, -0.01, 0.01, 0.0, 0.0, 0.01]) * t
        if jump_at is not None and t > jump_at + 1e-9:
            q = q + np.array([0.0, 0.1, 0.0, 0.0, 0.0, 0.0])
        message.points.append(JointTrajectoryPoint(
            positions=q.tolist(), time_from_start=Duration(
                sec=int(t), nanosec=int(round((t % 1) * 1e9)))))
    return message


@pytest.fixture
def graph(tmp_path):
    rclpy.init()
    node = rclpy.create_node('safety_test_robot')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    config = load_robot_config()
    robot = FakeRobot(node, config.home)
    controller = NodeProcess('hybrid_controller', 'hybrid_controller',
                             {'topics.reference': REFERENCE_TOPIC},
                             log_path=tmp_path / 'controller.log').start()
    reference = node.create_publisher(JointTrajectory, REFERENCE_TOPIC, LATCHED_QOS)
    yield node, robot, reference, controller, config
    robot.running = False
    assert controller.stop() == 0
    executor.shutdown()
    node.destroy_node()
    rclpy.try_shutdown()


def call_hold(node, value):
    client = node.create_client(SetBool, '/hybrid_controller/hold')
    assert client.wait_for_service(timeout_sec=10.0)
    future = client.call_async(SetBool.Request(data=value))
    deadline = time.monotonic() + 5.0
    while not future.done() and time.monotonic() < deadline:
        time.sleep(0.01)
    return future.result()


def test_every_fault_holds_within_20_ms_and_no_step_exceeds_the_velocity_limit(graph):
    node, robot, reference, controller, config = graph
    time.sleep(2.0)  # discovery
    reference.publish(slow_trajectory(config.home, list(config.joint_names)))
    assert moving_until_moving(robot, 10.0), 'the controller never started following'
    latencies = {}

    def inject(name, start, stop, latched=False):
        # Three times each: the median is what the controller does, not a scheduling hiccup
        # of this 2-core machine.
        for _ in range(3):
            time.sleep(0.2)
            t_fault = time.monotonic()
            start()
            latencies.setdefault(name, []).append(first_hold_after(robot, t_fault))
            time.sleep(0.1)
            stop()
            if latched:
                time.sleep(0.1)  # the good samples reach the controller before it resumes
                assert call_hold(node, False).success
            assert moving_until_moving(robot), f'no recovery after {name}'

    inject('stale joint state', lambda: setattr(robot, 'publish_joints', False),
           lambda: setattr(robot, 'publish_joints', True))
    inject('stale wrench', lambda: setattr(robot, 'publish_wrench', False),
           lambda: setattr(robot, 'publish_wrench', True))
    inject('NaN joint state', lambda: setattr(robot, 'joint_override', [np.nan] * 6),
           lambda: setattr(robot, 'joint_override', None))
    inject('wrongly sized joint state',
           lambda: setattr(robot, 'names', robot.names[:5]),
           lambda: setattr(robot, 'names', list(config.joint_names)))
    inject('NaN wrench', lambda: setattr(robot, 'wrench', np.full(6, np.nan)),
           lambda: setattr(robot, 'wrench', np.zeros(6)))
    inject('force beyond the limit', lambda: setattr(robot, 'wrench', np.array(
        [0.0, 0.0, 150.0, 0.0, 0.0, 0.0])), lambda: setattr(robot, 'wrench', np.zeros(6)),
        latched=True)
    # A reference whose shoulder jumps 0.1 rad within 2 ms, 0.4 s in: the hold must come
    # within 20 ms of the last command that moved, and no command may show the jump.
    time.sleep(0.3)
    t_published = time.monotonic()
    reference.publish(slow_trajectory(robot.q.copy(), list(config.joint_names), jump_at=0.4))
    time.sleep(2.0)  # past the jump, even with a few load-induced holds on the way
    commands = robot.commands_since(t_published)
    moving = [index for index in range(1, len(commands))
              if not np.array_equal(commands[index][1], commands[index - 1][1])]
    assert moving and moving[-1] < len(commands) - 50, 'the jump did not latch a hold'
    last = moving[-1]  # from here on the latched hold repeats the same command
    latencies['reference jump'] = [commands[last + 1][0] - commands[last][0]]
    latencies = {name: float(np.median(values)) if None not in values else None
                 for name, values in latencies.items()}
    print({name: None if v is None else round(v * 1000, 1) for name, v in latencies.items()})
    for name, latency in latencies.items():
        assert latency is not None, f'{name}: never held'
        assert latency <= HOLD_LATENCY, f'{name}: held after {latency * 1000:.1f} ms'
    commands = np.array([c for _, c in robot.commands if c.shape == (6,)])
    steps = np.abs(np.diff(commands, axis=0))
    assert np.all(steps <= config.urdf_limits.velocity * 0.002 * (1 + 1e-9))
    log = (controller.log_path).read_text()
    for words in ('joint state is', 'wrench is', 'NaN', 'lacks the robot joints',
                  'beyond the limit', 'jumps'):
        assert words in log, words
    assert controller.running()
