"""A Node whose publishers and subscriptions come without rclpy's default QoS-event handlers.

By default rclpy gives every publisher and subscription two event handlers (incompatible
QoS, incompatible type) that log a warning. Each is a waitable, and a SingleThreadedExecutor
builds its wait set anew in Python at every wake-up: it filters, enters, counts, adds and
afterwards checks every one of them. A node of the lockstep cell wakes several times a sim
step (its /clock, its inputs), so that work would be paid thousands of times a sim second
(the cells bench measures what it costs: docs/BENCHMARKS.md).

A mismatch is still reported: by the other endpoint (`ros2 topic echo`, rviz and rqt keep
rclpy's or rclcpp's defaults), and `ros2 topic info --verbose` shows both ends' QoS. An
endpoint created with event callbacks of its own keeps them. rclpy creates the node's
/parameter_events publisher and its /clock subscription (`use_sim_time`) through these
same methods, so they come without the handlers too.

A node on sim time that knows the time from its inputs' stamps can also do without rclpy's
/clock subscription (`forgo_clock_topic`): in the fast lockstep /clock comes every 2 ms of
sim time, and each one wakes the node's executor for a clock it does not read.
"""

from __future__ import annotations

from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.node import Node

from belt_common.rclpy_internals import detach_clock_topic


class LeanNode(Node):
    """rclpy's Node, its endpoints without the default QoS-event handlers (see the module)."""

    def create_publisher(self, *args, event_callbacks=None, **kwargs):
        if event_callbacks is None:
            event_callbacks = PublisherEventCallbacks(use_default_callbacks=False)
        return super().create_publisher(*args, event_callbacks=event_callbacks, **kwargs)

    def create_subscription(self, *args, event_callbacks=None, **kwargs):
        if event_callbacks is None:
            event_callbacks = SubscriptionEventCallbacks(use_default_callbacks=False)
        return super().create_subscription(*args, event_callbacks=event_callbacks, **kwargs)

    def forgo_clock_topic(self) -> None:
        """With use_sim_time: stop rclpy's time source from taking /clock for this node.

        The clock stays on ROS time, at the last /clock heard (0 before any), and moves only
        when the node sets it (`get_clock().set_ros_time_override`)."""
        detach_clock_topic(self)
