"""What node `sim` publishes: its topics' names and publishers, each step's state in the
lockstep's order, an episode's latched truth and pulley poses, and the physics'
diagnostics."""

from __future__ import annotations

import json
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseArray, PoseStamped, Vector3Stamped, WrenchStamped
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from belt_common.messages import matrix_to_pose, time_message
from belt_common.qos import LATCHED_QOS, STATE_PUBLISHER_QOS
from sim_bridge.recorder_hold import RecorderHold

COMMAND_TOPIC = '/forward_position_controller/commands'
JOINT_STATE_TOPIC = '/joint_states'
WRENCH_TOPIC = '/force_torque_sensor_broadcaster/wrench'
HUMAN_WRENCH_TOPIC = '/human/wrench'
HANDLE_WRENCH_TOPIC = '/handle/wrench'
BELT_STATE_TOPIC = '/sim/belt_state'
BELT_MARKERS_TOPIC = '/sim/belt_markers'
PULLEY_POSES_TOPIC = '/sim/pulley_poses'
# The target pulley where it really is, as a cell's measurement of it would report it (a
# touch probe, a camera): what a policy's goal is, and what demonstrations record.
TARGET_PULLEY_TOPIC = '/sim/target_pulley'
TRUTH_TOPIC = '/sim/truth'
HELD_TOPIC = '/sim/held'


class SimPublishers:
    """The sim's publishers, made on `node`."""

    def __init__(self, node: Node) -> None:
        def state(message_type, topic):
            return node.create_publisher(message_type, topic, STATE_PUBLISHER_QOS)
        self.joint_state = state(JointState, JOINT_STATE_TOPIC)
        self.handle = state(WrenchStamped, HANDLE_WRENCH_TOPIC)
        self.wrench = state(WrenchStamped, WRENCH_TOPIC)
        self.clock = state(Clock, '/clock')
        self.belt_state = state(Vector3Stamped, BELT_STATE_TOPIC)
        self.markers = node.create_publisher(MarkerArray, BELT_MARKERS_TOPIC, 10)
        self.pulleys = node.create_publisher(PoseArray, PULLEY_POSES_TOPIC, LATCHED_QOS)
        self.truth = node.create_publisher(String, TRUTH_TOPIC, LATCHED_QOS)
        self.target_pulley = node.create_publisher(PoseStamped, TARGET_PULLEY_TOPIC,
                                                   LATCHED_QOS)
        self.diagnostics = node.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.held = node.create_publisher(Clock, HELD_TOPIC, LATCHED_QOS)

    def send_state(self, state: dict[str, bytes]) -> None:
        """A step's state as written (CDR bytes by part): /clock, the wrenches, the belt's,
        and last the joint state (a lockstep controller steps on it, the step's other
        inputs sent)."""
        self.clock.publish(state['clock'])
        self.wrench.publish(state['wrench'])
        self.handle.publish(state['handle'])
        if 'belt' in state:
            self.belt_state.publish(state['belt'])
        self.joint_state.publish(state['joints'])

    def send_latched(self, messages: tuple[String, PoseArray, PoseStamped]) -> None:
        """An episode's truth, pulley poses and target pulley (`latched_messages`)."""
        for publisher, message in zip((self.truth, self.pulleys, self.target_pulley),
                                      messages, strict=True):
            publisher.publish(message)


def latched_messages(truth: dict, poses: dict[str, np.ndarray], target: str, base_frame: str,
                     stamp, reset_ns: int) -> tuple[String, PoseArray, PoseStamped]:
    """An episode's truth (JSON, with the pulleys' order), every pulley's pose (stamped
    `stamp`) and the target pulley's, stamped with the reset's sim time: a client knows the
    measurement is this episode's."""
    truth = {**truth, 'pulley_order': list(poses)}
    pulleys = PoseArray()
    pulleys.header.frame_id = base_frame
    pulleys.header.stamp = stamp
    pulleys.poses = [matrix_to_pose(pose) for pose in poses.values()]
    target_pose = PoseStamped()
    target_pose.header.frame_id = base_frame
    target_pose.header.stamp = time_message(reset_ns)
    target_pose.pose = matrix_to_pose(poses[target])
    return String(data=json.dumps(truth)), pulleys, target_pose


class RealTimeFactor:
    """Sim seconds per wall second over the window since the last `update`."""

    def __init__(self, timestep: float) -> None:
        self.timestep = timestep
        self.value = 0.0
        self._window = (time.monotonic(), 0)

    def update(self, steps: int) -> float:
        now = time.monotonic()
        began, began_steps = self._window
        if now > began:
            self.value = (steps - began_steps) * self.timestep / (now - began)
        self._window = (now, steps)
        return self.value


def recorder_statistics(hold: RecorderHold) -> dict:
    return {'recorder_waits': hold.waits, 'recorder_wait_s': round(hold.waited_s, 4),
            'recorder_longest_wait_s': round(hold.longest_s, 4),
            'recorder_timeouts': hold.timeouts}


def physics_diagnostics(values: dict[str, str], stats: dict[str, int], hold: RecorderHold,
                        fault: str | None, stamp) -> DiagnosticArray:
    """The 'sim: physics' status: `values` with the counters, warning on missed commands or
    a recorder that stopped reporting, an error on a simulation fault."""
    values = {**values, 'simulation_fault': fault or '',
              **{name: str(value) for name, value in stats.items()},
              **{name: str(value) for name, value in recorder_statistics(hold).items()}}
    level, message = DiagnosticStatus.OK, 'running'
    if stats['lockstep_misses']:
        level, message = DiagnosticStatus.WARN, 'commands missed the lockstep'
    if hold.timeouts:
        level, message = DiagnosticStatus.WARN, 'a recorder stopped reporting its progress'
    if fault is not None:
        level, message = DiagnosticStatus.ERROR, f'simulation fault: {fault}'
    status = DiagnosticStatus(level=level, name='sim: physics', message=message,
                              hardware_id='pybullet',
                              values=[KeyValue(key=k, value=v) for k, v in values.items()])
    array = DiagnosticArray(status=[status])
    array.header.stamp = stamp
    return array
