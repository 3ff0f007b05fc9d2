"""Graph tests: real node processes over DDS, isolated on a ROS domain of their own."""

import os
import time

import pytest

# A domain per test session keeps parallel runs (and anything else on this machine) apart;
# node processes started by the tests inherit it.
os.environ.setdefault('ROS_DOMAIN_ID', str(100 + os.getpid() % 100))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

import rclpy  # noqa: E402  (after the environment is set)


def observer_node(name: str):
    """A fixture's body: an rclpy node of the test process, in a context of its own, for
    looking at the graph from outside and calling it."""
    rclpy.init()
    node = rclpy.create_node(name)
    yield node
    node.destroy_node()
    rclpy.try_shutdown()


@pytest.fixture
def ros_node():
    yield from observer_node('graph_test_observer')


def wait_until(predicate, timeout: float, node=None, period: float = 0.05) -> bool:
    """Poll `predicate` (spinning `node` if given) until true or `timeout` seconds pass."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if node is not None:
            rclpy.spin_once(node, timeout_sec=period)
        else:
            time.sleep(period)
        if predicate():
            return True
    return False
