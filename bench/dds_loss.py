"""Where DDS loses reliable messages to a slow subscriber, in isolation (issue 17's evidence).

A publisher process sends `--topics` topics at 500 Hz (reliable, KEEP_LAST `--pub-depth`);
a subscriber process (reliable, KEEP_LAST `--depth`) takes them with rclpy's executor. The
subscriber is slowed one of two ways:

- `--block S`: its executor does not take anything for S s (its DDS threads still run): a
  subscriber that falls behind. What its queue cannot hold is replaced, oldest first.
- `--freeze S`: the whole process is stopped (SIGSTOP) for S s: a subscriber starved of the
  CPU. What Fast DDS's shared-memory port cannot hold must be resent from the publisher's
  history, on the publisher's heartbeat (3 s by default).

It prints what the subscriber got of the first topic: received, missing (by the values,
0..N-1) and DDS's message-lost count (the losses DDS itself noticed).

    python bench/dds_loss.py --freeze 0.3 --topics 8 --pub-depth 10
    python bench/dds_loss.py --block 4 --depth 1000
    python bench/dds_loss.py --publish-cost   # per publish at depths 10, 1000, 5000
"""

from __future__ import annotations

import argparse
import json
import signal
import subprocess
import sys
import time

import rclpy
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Int64

RATE = 500.0


def reliable(depth: int) -> QoSProfile:
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)


def publish(args) -> None:
    rclpy.init()
    node = rclpy.create_node('dds_loss_publisher')
    publishers = [node.create_publisher(Int64, f'/dds_loss{i}', reliable(args.pub_depth))
                  for i in range(args.topics)]
    while any(p.get_subscription_count() == 0 for p in publishers):
        time.sleep(0.01)
    time.sleep(1.0)  # the reliable handshakes complete
    start = time.monotonic()
    for k in range(int(args.seconds * RATE)):
        delay = start + k / RATE - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        for publisher in publishers:
            publisher.publish(Int64(data=k))
    time.sleep(4.0)  # a heartbeat period for the last resends
    print(json.dumps({'published_per_topic': int(args.seconds * RATE)}), flush=True)


def subscribe(args) -> None:
    rclpy.init()
    node = rclpy.create_node('dds_loss_subscriber')
    got, lost = {i: [] for i in range(args.topics)}, [0]
    events = SubscriptionEventCallbacks(
        message_lost=lambda status: lost.__setitem__(0, status.total_count))
    for i in range(args.topics):
        node.create_subscription(Int64, f'/dds_loss{i}', lambda m, i=i: got[i].append(m.data),
                                 reliable(args.depth),
                                 event_callbacks=events if i == 0 else None)
    while not got[0]:
        rclpy.spin_once(node, timeout_sec=0.01)
    if args.block:
        time.sleep(args.block)  # the executor takes nothing; DDS keeps receiving
    last = int(args.seconds * RATE) - 1
    deadline = time.monotonic() + args.seconds + 15.0
    while time.monotonic() < deadline and not (got[0] and got[0][-1] == last):
        rclpy.spin_once(node, timeout_sec=0.05)
    for _ in range(50):
        rclpy.spin_once(node, timeout_sec=0.01)
    first = got[0]
    print(json.dumps({'received': len(first),
                      'missing': (first[-1] - first[0] + 1) - len(first),
                      'dds_message_lost': lost[0],
                      'other_topics_received': [len(got[i]) for i in range(1, args.topics)]}),
          flush=True)


def publish_cost() -> None:
    """Per publish (thread CPU) at each depth, a reliable subscriber in another process."""
    results = {}
    for depth in (10, 1000, 5000):
        subscriber = subprocess.Popen([sys.executable, __file__, '--role', 'cost-subscriber',
                                       '--depth', str(depth)])
        rclpy.init()
        node = rclpy.create_node('dds_loss_cost')
        publisher = node.create_publisher(JointState, '/dds_loss_cost', reliable(depth))
        while publisher.get_subscription_count() == 0:
            time.sleep(0.05)
        time.sleep(1.0)
        message = JointState(name=['shoulder_pan_joint'] * 6, position=[0.1] * 6,
                             velocity=[0.0] * 6, effort=[0.0] * 6)
        began = time.thread_time()
        for _ in range(6000):
            publisher.publish(message)
            time.sleep(0.001)
        results[depth] = round((time.thread_time() - began) / 6000 * 1e6, 1)
        node.destroy_node()
        rclpy.try_shutdown()
        subscriber.kill()
        subscriber.wait()
    print(json.dumps({'us_per_publish_including_a_sleep_call': results}))


def cost_subscriber(args) -> None:
    rclpy.init()
    node = rclpy.create_node('dds_loss_cost_subscriber')
    node.create_subscription(JointState, '/dds_loss_cost', lambda m: None, reliable(args.depth))
    while True:
        rclpy.spin_once(node, timeout_sec=0.1)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--role', default='run', help=argparse.SUPPRESS)
    parser.add_argument('--seconds', type=float, default=8.0, help='s of publishing')
    parser.add_argument('--topics', type=int, default=1)
    parser.add_argument('--depth', type=int, default=1000, help="the subscriber's queue")
    parser.add_argument('--pub-depth', type=int, default=10, help="the publisher's history")
    parser.add_argument('--block', type=float, default=0.0, help="s the executor takes nothing")
    parser.add_argument('--freeze', type=float, default=0.0, help='s the process is stopped')
    parser.add_argument('--publish-cost', action='store_true')
    args = parser.parse_args()
    if args.publish_cost:
        publish_cost()
        return 0
    role = {'publisher': publish, 'subscriber': subscribe, 'cost-subscriber': cost_subscriber}
    if args.role in role:
        role[args.role](args)
        return 0
    common = [sys.executable, __file__, '--seconds', str(args.seconds), '--topics',
              str(args.topics), '--depth', str(args.depth), '--pub-depth', str(args.pub_depth),
              '--block', str(args.block)]
    subscriber = subprocess.Popen(common + ['--role', 'subscriber'], stdout=subprocess.PIPE,
                                  text=True)
    publisher = subprocess.Popen(common + ['--role', 'publisher'], stdout=subprocess.PIPE,
                                 text=True)
    if args.freeze:
        time.sleep(6.0)  # discovery, the publisher's 1 s, and some publishing
        subscriber.send_signal(signal.SIGSTOP)
        time.sleep(args.freeze)
        subscriber.send_signal(signal.SIGCONT)
    published = json.loads(publisher.communicate()[0].strip().splitlines()[-1])
    result = json.loads(subscriber.communicate()[0].strip().splitlines()[-1])
    print(json.dumps({**vars(args), **published, **result}))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
