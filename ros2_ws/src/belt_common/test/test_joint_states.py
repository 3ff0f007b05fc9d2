"""The joint-state monitor subscribes at the first request that needs the current pose, once
however many requests arrive together, and then has the robot's configuration."""

import threading
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
import rclpy
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from sensor_msgs.msg import JointState

from belt_common.joint_states import JointStateMonitor

JOINTS = ('a', 'b', 'c')
Q = [0.1, -0.2, 0.3]


@pytest.fixture
def nodes():
    # The default context: the monitor's wait ends when it is shut down, as a node's does.
    rclpy.init()
    executor = MultiThreadedExecutor(num_threads=4)
    monitored = rclpy.create_node('joint_state_monitored')
    robot = rclpy.create_node('joint_state_robot')
    publisher = robot.create_publisher(JointState, '/joint_states', 10)
    # Another robot's joints come first in the message: the monitor picks its own by name.
    message = JointState(name=['other', *reversed(JOINTS)], position=[9.0, *reversed(Q)])
    robot.create_timer(0.01, lambda: publisher.publish(message))
    executor.add_node(monitored)
    executor.add_node(robot)
    spinning = threading.Thread(target=executor.spin, daemon=True)
    spinning.start()
    yield monitored
    executor.shutdown()
    monitored.destroy_node()
    robot.destroy_node()
    rclpy.shutdown()


def joint_state_subscriptions(node) -> int:
    return sum(1 for s in node.subscriptions if s.topic_name == '/joint_states')


def test_the_first_request_subscribes_once_and_every_request_gets_the_configuration(nodes):
    monitor = JointStateMonitor(nodes, JOINTS, MutuallyExclusiveCallbackGroup())
    time.sleep(0.2)  # the robot publishes all along; nothing is heard before a request
    assert joint_state_subscriptions(nodes) == 0 and monitor.q is None
    with ThreadPoolExecutor(4) as requests:
        answers = list(requests.map(lambda _: monitor.current(max_age=1.0, wait=5.0),
                                    range(4)))
    assert joint_state_subscriptions(nodes) == 1
    for q in answers:
        np.testing.assert_array_equal(q, Q)
