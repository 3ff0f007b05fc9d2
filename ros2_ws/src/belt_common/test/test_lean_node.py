"""A LeanNode's endpoints, rclpy's own (/parameter_events, the sim-time /clock) included, put
no QoS-event handler in its executor's wait set; endpoints still deliver, and one created
with event callbacks of its own keeps them. One that forgoes /clock keeps the sim time it is
set to."""

import os
import time

from rclpy.clock_type import ClockType
from rclpy.event_handler import EventHandler, SubscriptionEventCallbacks
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.time import Time
from std_msgs.msg import String

from belt_common.lean_node import LeanNode
from belt_common.qos import LATCHED_QOS

TOPIC = f'/lean_node_test_{os.getpid()}'


def event_handlers(node: Node) -> int:
    return sum(isinstance(waitable, EventHandler) for waitable in node.waitables)


def test_a_lean_node_has_no_default_event_handlers_and_still_delivers(context):
    sim_time = [Parameter('use_sim_time', value=True)]  # rclpy subscribes to /clock itself
    plain = Node('lean_node_test_plain', context=context, parameter_overrides=sim_time)
    lean = LeanNode('lean_node_test_lean', context=context, parameter_overrides=sim_time)
    try:
        publishers = [node.create_publisher(String, TOPIC, LATCHED_QOS) for node in (plain, lean)]
        for node in (plain, lean):
            node.create_subscription(String, TOPIC + '_other', lambda _: None, LATCHED_QOS)
        # Two each for the plain node's 4 endpoints (the two above, /parameter_events, /clock).
        assert event_handlers(plain) == 8
        assert event_handlers(lean) == 0

        heard = []
        lean.create_subscription(String, TOPIC, heard.append, LATCHED_QOS)
        publishers[0].publish(String(data='over'))
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(lean)
        deadline = time.monotonic() + 10.0
        while not heard and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        executor.shutdown()
        assert [message.data for message in heard] == ['over']

        # An endpoint given its own callbacks keeps rclpy's handling of them.
        lean.create_subscription(String, TOPIC, lambda _: None, LATCHED_QOS,
                                 event_callbacks=SubscriptionEventCallbacks())
        assert event_handlers(lean) == 2
    finally:
        plain.destroy_node()
        lean.destroy_node()


def test_a_lean_node_that_forgoes_the_clock_topic_keeps_the_time_it_is_given(context):
    sim_time = [Parameter('use_sim_time', value=True)]
    node = LeanNode('lean_node_test_clockless', context=context, parameter_overrides=sim_time)
    try:
        def hears_clock() -> bool:
            return any(subscription.topic_name == '/clock'
                       for subscription in node.subscriptions)
        assert hears_clock()
        node.forgo_clock_topic()
        assert not hears_clock()
        clock = node.get_clock()
        assert clock.ros_time_is_active and clock.now().nanoseconds == 0
        clock.set_ros_time_override(Time(nanoseconds=1_234_000_000,
                                         clock_type=ClockType.ROS_TIME))
        assert clock.now().nanoseconds == 1_234_000_000
    finally:
        node.destroy_node()
