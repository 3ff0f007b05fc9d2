"""Benchmark the 500 Hz state publications from message objects (the baseline) and from
CDR bytes (belt_common.serialized, what the nodes do): the controller's tool pose, and the
simulator's state of a step (/clock, the wrist and handle wrenches, the belt state and the
joint state: five publications).

    source scripts/env.sh && python bench/state_publish.py --json out/bench/state_publish.json

One publisher per topic and one subscriber in another process (matched, with the nodes'
QoS), as in the cell. Each way publishes `--count` states (stamps 2 ms apart, the same
numbers each time), alternating the two ways over `--rounds` rounds so that a drift of the
machine's speed falls on both; the figure is this thread's CPU time per state, the
conversion of the numbers included (the baseline converts them as the nodes did before
they wrote bytes). Reports both, per round and over all, and their ratio, for each state.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import rclpy
from bench_output import write_figures
from geometry_msgs.msg import PoseStamped, Vector3Stamped, WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from belt_common.messages import matrix_to_pose, matrix_to_pose_values, time_message
from belt_common.qos import STATE_PUBLISHER_QOS
from belt_common.serialized import StampedWriter
from belt_description.robot import load_robot_config
from sim_bridge.state_writer import StepStateWriter

TOPICS = {'tool_pose': ('/bench/tool_pose', PoseStamped), 'clock': ('/bench/clock', Clock),
          'wrench': ('/bench/wrench', WrenchStamped), 'handle': ('/bench/handle', WrenchStamped),
          'belt': ('/bench/belt_state', Vector3Stamped),
          'joints': ('/bench/joint_states', JointState)}
SINK = f'''
import importlib
import rclpy
from belt_common.qos import STATE_SUBSCRIBER_QOS
rclpy.init()
node = rclpy.create_node('bench_state_sink')
for topic, (module, name) in {
        {topic: (message_type.__module__, message_type.__name__)
         for topic, message_type in TOPICS.values()}!r}.items():
    message_type = getattr(importlib.import_module(module), name)
    node.create_subscription(message_type, topic, lambda _: None, STATE_SUBSCRIBER_QOS,
                             raw=True)
rclpy.spin(node)
'''
JOINTS = load_robot_config().joint_names
STEP_NS = 2_000_000
PAUSE_EVERY = 50  # states between 1 ms pauses: the subscriber keeps up, as in the cell


def tool_pose_ways(publishers: dict):
    """The controller's tool pose: from a message (matrix_to_pose) and from bytes."""
    transform = np.eye(4)
    transform[:3, :3] = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    transform[:3, 3] = [0.61, -0.24, 0.375]
    publisher = publishers['tool_pose']
    message = PoseStamped()
    message.header.frame_id = 'base'
    writer = StampedWriter(PoseStamped, 'base')

    def from_message(stamp_ns: int) -> None:
        message.header.stamp.sec, message.header.stamp.nanosec = divmod(stamp_ns, 10**9)
        matrix_to_pose(transform, message.pose)
        publisher.publish(message)

    def from_bytes(stamp_ns: int) -> None:
        publisher.publish(writer.write(stamp_ns, matrix_to_pose_values(transform)))
    return from_message, from_bytes


def sim_state_ways(publishers: dict):
    """The simulator's state of a step: from messages (as sim.py filled them) and bytes
    (sim_bridge.state_writer, as it writes them now)."""
    rng = np.random.default_rng(0)
    position, velocity, effort = rng.normal(size=(3, len(JOINTS)))
    measured, handle_force = rng.normal(size=6), rng.normal(size=3)
    belt = (0.01, -0.002, 12.5)
    messages = {'clock': Clock(), 'wrench': WrenchStamped(), 'handle': WrenchStamped(),
                'belt': Vector3Stamped(), 'joints': JointState(name=list(JOINTS))}
    messages['wrench'].header.frame_id, messages['handle'].header.frame_id = 'tool0', 'base'
    writer = StepStateWriter(JOINTS, 'tool0', 'base')
    order = ('clock', 'wrench', 'handle', 'belt', 'joints')

    def from_message(stamp_ns: int) -> None:
        stamp = time_message(stamp_ns)
        messages['clock'].clock = stamp
        wrench = messages['wrench']
        wrench.header.stamp = stamp
        (wrench.wrench.force.x, wrench.wrench.force.y, wrench.wrench.force.z,
         wrench.wrench.torque.x, wrench.wrench.torque.y, wrench.wrench.torque.z) = \
            measured.tolist()
        handle = messages['handle']
        handle.header.stamp = stamp
        handle.wrench.force.x, handle.wrench.force.y, handle.wrench.force.z = \
            handle_force.tolist()
        messages['belt'].header.stamp = stamp
        messages['belt'].vector.x, messages['belt'].vector.y, messages['belt'].vector.z = belt
        joint_state = messages['joints']
        joint_state.header.stamp = stamp
        joint_state.position = position.tolist()
        joint_state.velocity = velocity.tolist()
        joint_state.effort = effort.tolist()
        for name in order:
            publishers[name].publish(messages[name])

    def from_bytes(stamp_ns: int) -> None:
        state = writer.write(stamp_ns, stamp_ns, position, velocity, effort, measured,
                             handle_force, belt)
        for name in order:
            publishers[name].publish(state[name])
    return from_message, from_bytes


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--json', type=Path)
    parser.add_argument('--count', type=int, default=20_000)
    parser.add_argument('--rounds', type=int, default=3)
    args = parser.parse_args()
    if args.count < 1 or args.rounds < 1:
        parser.error('--count and --rounds must be at least 1')
    sink = subprocess.Popen([sys.executable, '-c', SINK])
    rclpy.init()
    node = rclpy.create_node('bench_state_publish')
    runs: dict[str, dict[str, list[float]]] = {}
    try:
        publishers = {name: node.create_publisher(message_type, topic, STATE_PUBLISHER_QOS)
                      for name, (topic, message_type) in TOPICS.items()}
        deadline = time.monotonic() + 30.0
        while any(p.get_subscription_count() < 1 for p in publishers.values()):
            if time.monotonic() > deadline or sink.poll() is not None:
                raise SystemExit('the subscriber process did not match within 30 s')
            time.sleep(0.05)
        for state, ways in (('tool_pose', tool_pose_ways), ('sim_state', sim_state_ways)):
            from_message, from_bytes = ways(publishers)
            runs[state] = {'message': [], 'bytes': []}
            for round_index in range(args.rounds):
                for name, publish in (('message', from_message), ('bytes', from_bytes)):
                    began = time.thread_time()
                    for i in range(args.count):
                        publish(i * STEP_NS)
                        if i % PAUSE_EVERY == 0:
                            time.sleep(0.001)
                    runs[state][name].append(1e6 * (time.thread_time() - began) / args.count)
                print(f'[bench] {state}: round {round_index + 1} of {args.rounds}', flush=True)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        sink.kill()
        sink.wait()
    figures = {'count': args.count, 'rounds': args.rounds}
    for state, prefix in (('tool_pose', ''), ('sim_state', 'sim_state_')):
        message_us, bytes_us = (float(np.mean(runs[state][way])) for way in ('message', 'bytes'))
        figures.update({
            f'{prefix}message_us': round(message_us, 1), f'{prefix}bytes_us': round(bytes_us, 1),
            f'{prefix}bytes_over_message': round(bytes_us / message_us, 3),
            f'{prefix}message_us_runs': [round(x, 1) for x in runs[state]['message']],
            f'{prefix}bytes_us_runs': [round(x, 1) for x in runs[state]['bytes']]})
    write_figures(args.json, figures)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
