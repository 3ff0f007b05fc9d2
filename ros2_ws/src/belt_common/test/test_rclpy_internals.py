"""Every behaviour of rclpy's non-public API that belt_common.rclpy_internals relies on.

An rclpy upgrade that changes one of them fails here, with the behaviour's name, before a
node misbehaves: the wait set's readiness and guard wake-up, the take's bytes and message
info, the message-lost status, the time source's detach, the parameter overrides and the
rcl error type.
"""

import os
import time

import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.guard_condition import GuardCondition
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.time import Time
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

from belt_common.qos import LATCHED_QOS
from belt_common.rclpy_internals import (
    RCLError,
    SubscriptionWaitSet,
    detach_clock_topic,
    message_lost_events,
    parameter_overrides,
    take_all,
    take_one,
)

TOPIC = f'/rclpy_internals_test_{os.getpid()}'


@pytest.fixture
def node(context):
    node = Node('rclpy_internals_test', context=context)
    yield node
    node.destroy_node()


def wait_until_matched(publisher, seconds: float = 10.0) -> None:
    deadline = time.monotonic() + seconds
    while publisher.get_subscription_count() == 0:
        assert time.monotonic() < deadline, 'the subscription never matched'
        time.sleep(0.01)


def test_the_wait_set_times_out_wakes_on_a_message_and_on_a_guard(context, node):
    subscription = node.create_subscription(String, TOPIC, lambda _: None, LATCHED_QOS)
    guard = GuardCondition(None, None, context=context)
    wait_set = SubscriptionWaitSet(context, 1, 1)

    began = time.monotonic()
    assert wait_set.wait((subscription,), 0.1, (guard,)) == (False, False)
    assert 0.09 <= time.monotonic() - began < 5.0

    guard.trigger()
    assert wait_set.wait((subscription,), 5.0, (guard,)) == (False, True)
    assert wait_set.wait((subscription,), 0.05, (guard,)) == (False, False)  # once only

    publisher = node.create_publisher(String, TOPIC, LATCHED_QOS)
    wait_until_matched(publisher)
    publisher.publish(String(data='one'))
    began = time.monotonic()
    assert wait_set.wait((subscription,), 5.0) == (True, False)
    assert time.monotonic() - began < 5.0
    node.destroy_guard_condition(guard)


def test_the_wait_set_refuses_more_entities_than_it_holds(context, node):
    subscription = node.create_subscription(String, TOPIC, lambda _: None, LATCHED_QOS)
    with pytest.raises(ValueError, match='do not fit'):
        SubscriptionWaitSet(context, 0).wait((subscription,), 0.0)


def test_takes_give_bytes_or_messages_in_order_with_the_info_the_recorder_reads(node):
    subscriptions = {raw: node.create_subscription(String, TOPIC, lambda _: None, 10, raw=raw)
                     for raw in (True, False)}
    publisher = node.create_publisher(String, TOPIC, 10)
    wait_until_matched(publisher)
    for text in ('a', 'b', 'c'):
        publisher.publish(String(data=text))
    wait_set = SubscriptionWaitSet(node.context, 1)
    for subscription in subscriptions.values():
        assert wait_set.wait((subscription,), 5.0)[0]
    time.sleep(0.2)  # all three delivered on loopback

    first = take_one(subscriptions[False], False)
    assert first is not None and first[0].data == 'a'
    rest = take_all(subscriptions[False], False)
    assert [message.data for message, _ in rest] == ['b', 'c']
    assert take_one(subscriptions[False], False) is None and take_all(
        subscriptions[False], False) == []

    raw = take_all(subscriptions[True], True)
    assert len(raw) == 3 and all(isinstance(data, bytes) for data, _ in raw)
    info = raw[0][1]
    assert {'source_timestamp', 'received_timestamp',
            'publication_sequence_number'} <= set(info)
    assert [info['publication_sequence_number'] for _, info in raw] == sorted(
        info['publication_sequence_number'] for _, info in raw)
    assert abs(info['received_timestamp'] - time.time_ns()) < 60e9  # wall clock, ns


def test_the_message_lost_status_is_a_handle_with_a_total_count(node):
    subscription = node.create_subscription(String, TOPIC, lambda _: None, LATCHED_QOS)
    events = message_lost_events(subscription)
    assert events is not None  # Fast DDS reports it
    with events:
        status = events.take_event()
    assert status is None or status.total_count == 0
    events.destroy_when_not_in_use()


def test_a_detached_time_source_no_longer_takes_clock(context):
    node = Node('rclpy_internals_clock', context=context,
                parameter_overrides=[Parameter('use_sim_time', value=True)])
    try:
        assert [s.topic_name for s in node.subscriptions] == ['/clock']
        detach_clock_topic(node)
        assert list(node.subscriptions) == [] and node.get_clock().ros_time_is_active
        publisher = node.create_publisher(Clock, '/clock', 10)
        publisher.publish(Clock(clock=Time(seconds=7).to_msg()))
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        executor.spin_once(timeout_sec=0.2)
        executor.shutdown()
        assert node.get_clock().now().nanoseconds == 0
    finally:
        node.destroy_node()


def test_parameter_overrides_hold_the_command_line_and_undeclared_names():
    context = Context()
    rclpy.init(context=context, args=['node', '--ros-args', '-p', 'declared:=2.5',
                                      '-p', 'never_declared:=hello'])
    try:
        node = Node('rclpy_internals_overrides', context=context)
        try:
            node.declare_parameter('declared', 1.0)
            overrides = parameter_overrides(node)
            assert overrides['declared'].value == 2.5
            assert overrides['never_declared'].value == 'hello'
            assert node.get_parameter('declared').value == 2.5
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


def test_a_failed_rcl_call_raises_rcl_error():
    context = Context()
    rclpy.init(context=context)
    node = Node('rclpy_internals_error', context=context)
    publisher = node.create_publisher(String, TOPIC, 10)
    rclpy.shutdown(context=context)
    with pytest.raises(RCLError):
        publisher.publish(String(data='after shutdown'))
    node.destroy_node()
