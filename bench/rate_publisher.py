"""Publishes the recorder's six high-rate topics at a fixed rate from its own process.

Used by bench/recorder.py and the recorder graph tests as the "robot": one message per
topic per tick on a monotonic schedule, with realistic payloads (a UR10e joint state,
wrenches, a tool pose, a correction, the clock) whose header stamps are the tick times.
Prints one JSON line with what was sent.

    python bench/rate_publisher.py --rate 500 --duration 60 [--wait-for-subscribers 20]
"""

from __future__ import annotations

import argparse
import json
import math
import time

import rclpy
from geometry_msgs.msg import PoseStamped, Vector3Stamped, WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from belt_common.qos import STATE_PUBLISHER_QOS

TOPICS = {'/joint_states': JointState,
          '/force_torque_sensor_broadcaster/wrench': WrenchStamped,
          '/hybrid_controller/tool_pose': PoseStamped,
          '/hybrid_controller/correction': Vector3Stamped,
          '/human/wrench': WrenchStamped,
          '/clock': Clock}
JOINTS = ['shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint', 'wrist_1_joint',
          'wrist_2_joint', 'wrist_3_joint']


def message(topic: str, tick: int, stamp_ns: int):
    """The tick's message on `topic`: smooth signals of time so resampling can be checked."""
    t = tick * 0.002
    kind = TOPICS[topic]
    msg = kind()
    if kind is Clock:
        msg.clock.sec, msg.clock.nanosec = divmod(stamp_ns, 1_000_000_000)
        return msg
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    msg.header.frame_id = 'base_link'
    if kind is JointState:
        msg.name = JOINTS
        msg.position = [0.1 * math.sin(t + i) for i in range(6)]
        msg.velocity = [0.1 * math.cos(t + i) for i in range(6)]
        msg.effort = [0.0] * 6
    elif kind is WrenchStamped:
        msg.wrench.force.x, msg.wrench.force.z = 5.0 * math.sin(t), -10.0
        msg.wrench.torque.y = 0.2 * math.cos(t)
    elif kind is PoseStamped:
        msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = 0.7, 0.1 * t, 0.2
        msg.pose.orientation.x, msg.pose.orientation.y = 0.7071068, -0.7071068
    else:  # Vector3Stamped correction
        msg.vector.y = 0.01 * math.sin(t)
    return msg


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--rate', type=float, default=500.0)
    parser.add_argument('--duration', type=float, default=60.0)
    parser.add_argument('--topics', nargs='*', default=list(TOPICS))
    parser.add_argument('--wait-for-subscribers', type=float, default=20.0,
                        help='s to wait until every topic has a subscriber before starting')
    args = parser.parse_args()
    rclpy.init()
    node = rclpy.create_node('rate_publisher')
    publishers = {topic: node.create_publisher(TOPICS[topic], topic, STATE_PUBLISHER_QOS)
                  for topic in args.topics}
    deadline = time.monotonic() + args.wait_for_subscribers
    while time.monotonic() < deadline and any(
            p.get_subscription_count() == 0 for p in publishers.values()):
        time.sleep(0.05)
    matched = all(p.get_subscription_count() > 0 for p in publishers.values())
    time.sleep(0.5)  # matched is not yet acknowledged: let reliable handshakes finish
    clock = node.get_clock()
    ticks = int(round(args.duration * args.rate))
    start = time.monotonic()
    late = 0
    for tick in range(ticks):
        due = start + tick / args.rate
        delay = due - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        elif delay < -1.0 / args.rate:
            late += 1
        stamp = clock.now().nanoseconds
        for topic, publisher in publishers.items():
            publisher.publish(message(topic, tick, stamp))
    elapsed = time.monotonic() - start
    time.sleep(0.5)  # let the last reliable samples be acknowledged before leaving
    print(json.dumps({'sent_per_topic': ticks, 'topics': list(publishers),
                      'messages_sent': ticks * len(publishers), 'elapsed_s': elapsed,
                      'late_ticks': late, 'subscribers_matched': matched}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
