"""Node `player`: plays a rosbag2 MCAP bag back like `ros2 bag play`, then exits.

Messages are published in log-time order as the recorded raw CDR bytes (never
deserialised), each at its recorded offset from the start divided by `rate`, on the
monotonic clock (a playback thread sleeps until each message is due, so load delays a
message but never shifts the ones after it). Each topic is offered the QoS its publishers
offered when recording (`playback.offer_qos`). Remap topics with the standard ROS
arguments: `--ros-args -r /joint_states:=/replay/joint_states`.

    player --ros-args -p bag:=demos/episode_x [-p rate:=2.0] [-p loop:=true]
        [-p start_offset:=1.5] [-p topics:="['/joint_states']"] [-p clock_hz:=100.0]
        [-p wait_for_subscribers:=5.0]
"""

from __future__ import annotations

import sys
import threading
import time

import rclpy
from rclpy.duration import Duration
from rclpy.exceptions import InvalidParameterValueException
from rclpy.executors import ExternalShutdownException
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from rosgraph_msgs.msg import Clock

from belt_common.answering_node import AnsweringNode
from belt_common.messages import message_class
from belt_common.node_main import init_rclpy
from belt_common.parameter_schema import Params
from belt_common.parameters import NodeParameters
from belt_common.rclpy_internals import RCLError
from belt_description.config import ConfigError
from demo_recorder.bag_reader import BagReadError, read_bag
from demo_recorder.playback import CLOCK_TOPIC, OfferedQos, offer_qos, plan_playback


def checked(params: Params) -> Params:
    """`params` if they name a bag to play, else a ConfigError."""
    if not params.bag:
        raise ConfigError('player parameters', 'bag', 'give the bag to play (-p bag:=PATH)')
    return params


def qos_profile(offered: OfferedQos) -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=offered.depth,
        reliability=ReliabilityPolicy[offered.reliability.upper()],
        durability=DurabilityPolicy[offered.durability.upper()],
        deadline=Duration(nanoseconds=offered.deadline_ns),
        lifespan=Duration(nanoseconds=offered.lifespan_ns),
        liveliness=LivelinessPolicy[offered.liveliness.upper()],
        liveliness_lease_duration=Duration(nanoseconds=offered.liveliness_lease_duration_ns))


class PlayerNode(AnsweringNode):

    def __init__(self) -> None:
        super().__init__('player')
        config = NodeParameters(self, 'demo_recorder', 'player', checked).config
        self.config = config
        path, topics = config.bag, list(config.topics) or None
        self.loop = config.loop
        self.clock_hz = config.clock_hz
        self.bag = read_bag(path)
        for note in self.bag.notes:
            self.get_logger().warning(note)
        self.plan = plan_playback(self.bag, topics=topics,
                                  start_offset=config.start_offset, rate=config.rate,
                                  publish_clock=self.clock_hz > 0.0)
        self.publishers_by_topic = {}
        missing = {}
        for topic in sorted({message.topic for message in self.plan.messages}):
            info = self.bag.topics[topic]
            try:
                message_type = message_class(info.msgtype)
            except (ImportError, AttributeError, ValueError):
                missing[topic] = info.msgtype
                continue
            self.publishers_by_topic[topic] = self.create_publisher(
                message_type, topic, qos_profile(offer_qos(info.offered_qos_profiles)))
        if missing:
            playable = sorted(self.publishers_by_topic)
            raise ValueError(f'bag {self.bag.mcap_path}: message types not installed here: '
                             f'{missing}; the other topics can be played with '
                             f'-p topics:="{playable}"')
        self.clock_publisher = (self.create_publisher(Clock, CLOCK_TOPIC, 10)
                                if self.clock_hz > 0.0 else None)
        self.stopping = threading.Event()
        self.published = 0

    def wait_for_subscribers(self) -> None:
        timeout = self.config.wait_for_subscribers
        deadline = time.monotonic() + timeout
        while timeout > 0 and not self.stopping.is_set() and time.monotonic() < deadline:
            lonely = [t for t, p in self.publishers_by_topic.items()
                      if p.get_subscription_count() == 0]
            if not lonely:
                return
            self.stopping.wait(0.05)
        if timeout > 0 and not self.stopping.is_set():
            self.get_logger().warning(f'no subscriber after {timeout} s on {lonely}; playing')

    def play(self) -> None:
        """Publish the plan (again and again with `loop`) until done or `stop()`."""
        self.wait_for_subscribers()
        plan = self.plan
        self.get_logger().info(
            f'playing {len(plan.messages)} messages on {sorted(self.publishers_by_topic)} '
            f'from {self.bag.mcap_path} at rate {plan.rate}')
        while not self.stopping.is_set():
            start = time.monotonic_ns()
            clock = None
            if self.clock_publisher is not None:
                clock = threading.Thread(target=self._publish_clock, args=(start,), daemon=True)
                clock.start()
            for index, message in enumerate(plan.messages):
                delay = (start + plan.wall_offset_ns(index) - time.monotonic_ns()) * 1e-9
                if delay > 0 and self.stopping.wait(delay):
                    break
                self.publishers_by_topic[message.topic].publish(message.data)
                self.published += 1
            if not self.loop:
                break
        self.get_logger().info(f'published {self.published} messages')
        self.stopping.set()

    def _publish_clock(self, start_ns: int) -> None:
        period = 1.0 / self.clock_hz
        while not self.stopping.is_set():
            elapsed = time.monotonic_ns() - start_ns
            if elapsed > self.plan.duration_ns and not self.loop:
                return
            stamp = self.plan.bag_time_ns(elapsed)
            message = Clock()
            message.clock.sec, message.clock.nanosec = divmod(stamp, 1_000_000_000)
            self.clock_publisher.publish(message)
            self.stopping.wait(period)

    def stop(self) -> None:
        self.stopping.set()


def main(args: list[str] | None = None) -> int:
    """Play the bag and exit 0 when done; a bad bag or parameter exits 2 with one line."""
    init_rclpy(args)
    node = playback = None
    try:
        node = PlayerNode()
        playback = threading.Thread(target=node.play, name='playback', daemon=True)
        playback.start()
        while playback.is_alive():
            rclpy.spin_once(node, timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (BagReadError, ConfigError, ValueError, InvalidParameterValueException) as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
    except (RCLError, RuntimeError):  # after BagReadError, itself a RuntimeError
        if rclpy.ok():  # not the SIGINT shutdown race (see belt_common.node_main)
            raise
    finally:
        if node is not None:
            node.stop()
            if playback is not None:
                playback.join(timeout=1.0)  # it is between two publishes within a ms
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
