"""The sim's command inbox (one process, two rclpy nodes): a command published is handed
over by the thread that waits, in order; a wait with nothing ends at its timeout; a wake-up
from another thread ends it at once; the executor never runs the subscription."""

import os
import threading
import time

import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from std_msgs.msg import Float64MultiArray

from belt_common.qos import COMMAND_QOS
from sim_bridge.command_inbox import CommandInbox

TOPIC = f'/command_inbox_test_{os.getpid()}'


@pytest.fixture
def nodes():
    context = Context()
    rclpy.init(context=context)
    sim = rclpy.create_node('command_inbox_test_sim', context=context)
    controller = rclpy.create_node('command_inbox_test_controller', context=context)
    yield sim, controller
    sim.destroy_node()
    controller.destroy_node()
    rclpy.shutdown(context=context)


def test_commands_are_handed_over_by_the_waiting_thread_and_a_wake_up_ends_a_wait(nodes):
    sim, controller = nodes
    taken = []
    inbox = CommandInbox(sim, TOPIC, COMMAND_QOS,
                         lambda message: taken.append((threading.get_ident(),
                                                       list(message.data))))
    publisher = controller.create_publisher(Float64MultiArray, TOPIC, COMMAND_QOS)
    deadline = time.monotonic() + 10.0
    while publisher.get_subscription_count() == 0 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert publisher.get_subscription_count() == 1

    began = time.monotonic()
    assert inbox.wait(0.2) is False and taken == []
    assert 0.15 < time.monotonic() - began < 1.0  # (its timeout, give or take the load)

    # The executor spins the sim node meanwhile and must leave the subscription alone.
    executor = SingleThreadedExecutor(context=sim.context)
    executor.add_node(sim)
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
