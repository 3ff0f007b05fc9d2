"""Benchmark the controller's tool pose publication: from a message object (the baseline)
and from CDR bytes (serialized.StampedWriter, what the controller does).

    source scripts/env.sh && python bench/state_publish.py --json out/bench/state_publish.json

One publisher and one subscriber in another process (matched, with the controller's QoS),
as in the cell. Each way publishes `--count` tool poses (stamps 2 ms apart, the pose from
the same 4x4 transform), alternating the two ways over `--rounds` rounds so that a drift
of the machine's speed falls on both; the figure is this thread's CPU time per
publication, conversion of the transform included. Reports both, per round and over all,
and their ratio.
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
from geometry_msgs.msg import PoseStamped

from belt_common.messages import matrix_to_pose, matrix_to_pose_values
from belt_common.qos import STATE_PUBLISHER_QOS
from hybrid_controller.serialized import StampedWriter

TOPIC = '/bench/tool_pose'
SINK = f'''
import rclpy
from geometry_msgs.msg import PoseStamped
from belt_common.qos import STATE_SUBSCRIBER_QOS
rclpy.init()
node = rclpy.create_node('bench_tool_pose_sink')
node.create_subscription(PoseStamped, {TOPIC!r}, lambda _: None, STATE_SUBSCRIBER_QOS, raw=True)
rclpy.spin(node)
'''
STEP_NS = 2_000_000
PAUSE_EVERY = 50  # publications between 1 ms pauses: the subscriber keeps up, as in the cell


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
    node = rclpy.create_node('bench_tool_pose')
    try:
        publisher = node.create_publisher(PoseStamped, TOPIC, STATE_PUBLISHER_QOS)
        deadline = time.monotonic() + 30.0
        while publisher.get_subscription_count() < 1:
            if time.monotonic() > deadline or sink.poll() is not None:
                raise SystemExit('the subscriber process did not match within 30 s')
            time.sleep(0.05)
        transform = np.eye(4)
        transform[:3, :3] = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
        transform[:3, 3] = [0.61, -0.24, 0.375]
        message = PoseStamped()
        message.header.frame_id = 'base'
        writer = StampedWriter(PoseStamped, 'base')

        def from_message(stamp_ns: int) -> None:
            message.header.stamp.sec, message.header.stamp.nanosec = divmod(stamp_ns, 10**9)
            matrix_to_pose(transform, message.pose)
            publisher.publish(message)

        def from_bytes(stamp_ns: int) -> None:
            publisher.publish(writer.write(stamp_ns, matrix_to_pose_values(transform)))

        runs: dict[str, list[float]] = {'message': [], 'bytes': []}
        for _ in range(args.rounds):
            for name, publish in (('message', from_message), ('bytes', from_bytes)):
                began = time.thread_time()
                for i in range(args.count):
                    publish(i * STEP_NS)
                    if i % PAUSE_EVERY == 0:
                        time.sleep(0.001)
                runs[name].append(1e6 * (time.thread_time() - began) / args.count)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        sink.kill()
        sink.wait()
    message_us, bytes_us = (float(np.mean(runs[name])) for name in ('message', 'bytes'))
    write_figures(args.json, {
        'count': args.count, 'rounds': args.rounds,
        'message_us': round(message_us, 1), 'bytes_us': round(bytes_us, 1),
        'bytes_over_message': round(bytes_us / message_us, 3),
        'message_us_runs': [round(x, 1) for x in runs['message']],
        'bytes_us_runs': [round(x, 1) for x in runs['bytes']],
    })
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
