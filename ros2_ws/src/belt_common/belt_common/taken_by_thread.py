"""A callback group the executor never runs: a thread of the node's own takes its messages.

rclpy's executor rebuilds its wait set in Python at every wake-up and hands a message over
in several more steps; for a 500 Hz input a thread that waits on the subscription and
takes each message itself (`take_message`, as rclpy's own `wait_for_message` does) costs a
fraction of that, and is one thread hand-over fewer. A subscription in this group stays in
the graph as the node's own, but never enters the executor's wait set.
"""

from __future__ import annotations

from rclpy.callback_groups import CallbackGroup


class TakenByThread(CallbackGroup):
    """Subscriptions the executor leaves alone (see the module)."""

    def can_execute(self, entity) -> bool:
        return False

    def beginning_execution(self, entity) -> bool:
        return False

    def ending_execution(self, entity) -> None:
        pass
