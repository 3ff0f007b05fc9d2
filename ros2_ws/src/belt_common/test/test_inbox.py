"""belt_common.inbox (one process, two rclpy nodes): messages are handed over by the thread
that waits, in order, the subscriptions in the order they were made; a wait with nothing
ends at its timeout; a wake-up from another thread ends it at once; the executor never runs
the subscriptions; after `unsubscribe_all` nothing more is taken and the graph shows no
subscription."""

import os
import threading
import time

import pytest
import rclpy
import rclpy.duration
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Float64MultiArray

from belt_common.inbox import Inbox
from belt_common.qos import COMMAND_QOS, LOCKSTEP_QOS

TOPIC = f'/inbox_test_{os.getpid()}'


@pytest.fixture
def nodes():
    context = Context()
    rclpy.init(context=context)
    taker = rclpy.create_node('inbox_test_taker', context=context)
    sender = rclpy.create_node('inbox_test_sender', context=context)
    yield taker, sender
    taker.destroy_node()
    sender.destroy_node()
    rclpy.shutdown(context=context)


def matched(publisher, count: int = 1) -> bool:
    deadline = time.monotonic() + 10.0
    while publisher.get_subscription_count() != count and time.monotonic() < deadline:
        time.sleep(0.01)
    return publisher.get_subscription_count() == count


def test_messages_are_handed_over_by_the_waiting_thread_and_a_wake_up_ends_a_wait(nodes):
    taker, sender = nodes
    taken = []
    inbox = Inbox(taker)
    inbox.subscribe(Float64MultiArray, TOPIC, COMMAND_QOS,
                    lambda message: taken.append((threading.get_ident(), list(message.data))))
    publisher = sender.create_publisher(Float64MultiArray, TOPIC, COMMAND_QOS)
    assert matched(publisher)

    began = time.monotonic()
    assert inbox.wait(0.2) is False and taken == []
    assert 0.15 < time.monotonic() - began < 1.0  # (its timeout, give or take the load)

    # The executor spins the taking node meanwhile and must leave the subscription alone.
    executor = SingleThreadedExecutor(context=taker.context)
    executor.add_node(taker)
    spinning = threading.Thread(target=lambda: executor.spin_once(timeout_sec=0.5))
    spinning.start()
    for value in (1.0, 2.0):
        publisher.publish(Float64MultiArray(data=[value] * 6))
    spinning.join()
    executor.shutdown()
    deadline = time.monotonic() + 10.0
    while not (taken and taken[-1][1] == [2.0] * 6) and time.monotonic() < deadline:
        inbox.wait(0.1)
    # COMMAND_QOS keeps the newest one waiting: at least the last, each once, by this thread.
    assert [data for _, data in taken][-1] == [2.0] * 6
    assert len(taken) <= 2 and {ident for ident, _ in taken} == {threading.get_ident()}

    threading.Timer(0.05, inbox.wake).start()
    began = time.monotonic()
    assert inbox.wait(5.0) is True  # woken, nothing taken
    assert time.monotonic() - began < 2.0
    assert inbox.wait(0.05) is False  # a wake-up ends one wait only


def test_one_take_hands_over_every_message_by_subscription_and_unsubscribing_ends_it(nodes):
    taker, sender = nodes
    taken = []
    inbox = Inbox(taker)
    topics = (TOPIC + '_first', TOPIC + '_second')
    for topic in topics:
        inbox.subscribe(Float64MultiArray, topic, LOCKSTEP_QOS,
                        lambda message, topic=topic: taken.append((topic, message.data[0])))
    publishers = [sender.create_publisher(Float64MultiArray, topic, LOCKSTEP_QOS)
                  for topic in topics]
    assert all(matched(publisher) for publisher in publishers)
    # The second topic's messages sent first; acknowledged (reliable), so all of them wait
    # in the taking node's readers before the one take.
    for value in range(5):
        publishers[1].publish(Float64MultiArray(data=[float(value)]))
        publishers[0].publish(Float64MultiArray(data=[float(value)]))
    assert all(publisher.wait_for_all_acked(rclpy.duration.Duration(seconds=10.0))
               for publisher in publishers)
    assert inbox.take() is True
    assert taken == [(topic, float(value)) for topic in topics for value in range(5)]
    assert inbox.take() is False

    inbox.unsubscribe_all()
    assert all(matched(publisher, 0) for publisher in publishers)
    publishers[0].publish(Float64MultiArray(data=[9.0]))
    assert inbox.wait(0.2) is False and len(taken) == 10


def test_a_raw_subscription_hands_over_the_serialized_message(nodes):
    taker, sender = nodes
    taken = []
    inbox = Inbox(taker)
    inbox.subscribe(Float64MultiArray, TOPIC, LOCKSTEP_QOS, taken.append, raw=True)
    publisher = sender.create_publisher(Float64MultiArray, TOPIC, LOCKSTEP_QOS)
    assert matched(publisher)
    sent = Float64MultiArray(data=[0.5, -1.0, 2.0 ** 40])
    publisher.publish(sent)
    deadline = time.monotonic() + 10.0
    while not taken and time.monotonic() < deadline:
        inbox.wait(0.1)
    assert len(taken) == 1 and isinstance(taken[0], bytes)
    assert taken[0] == serialize_message(sent)
    assert deserialize_message(taken[0], Float64MultiArray) == sent
