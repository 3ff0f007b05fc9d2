"""The controller's joint commands, taken by the sim's physics thread itself.

In the fast lockstep the physics thread waits for one command after every state it
publishes. Delivered by the node's executor, each command woke the executor thread (a wait
set rebuilt in Python, the message handed over in several more steps) and then the physics
thread: that executor thread took 30 % of the sim's CPU, and a step had two thread
hand-overs instead of one. Here the subscription
is in a callback group the executor never runs (`TakenByThread`), and the physics thread
waits on it with a wait set of its own, as the controller's loop waits for joint states.
A guard condition lets another thread end a wait (a reset, the node's shutdown).
"""

from __future__ import annotations

from collections.abc import Callable
from contextlib import ExitStack

from rclpy.guard_condition import GuardCondition
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile
from std_msgs.msg import Float64MultiArray

from belt_common.taken_by_thread import TakenByThread


class CommandInbox:
    """Commands on `topic`, each handed to `on_command` in the thread that takes them."""

    def __init__(self, node: Node, topic: str, qos: QoSProfile,
                 on_command: Callable[[Float64MultiArray], None]) -> None:
        self._on_command = on_command
        group = TakenByThread()
        # The callbacks never run: the executor leaves both alone.
        self._subscription = node.create_subscription(Float64MultiArray, topic,
                                                      lambda _: None, qos,
                                                      callback_group=group)
        self._wake = GuardCondition(None, group, context=node.context)
        self._wait_set = _rclpy.WaitSet(1, 1, 0, 0, 0, 0, node.context.handle)

    def take(self) -> bool:
        """Hand every command waiting over to `on_command`; whether there was one."""
        taken = False
        while True:
            with self._subscription.handle:
                result = self._subscription.handle.take_message(
                    self._subscription.msg_type, False)
            if result is None:
                return taken
            self._on_command(result[0])
            taken = True

    def wait(self, timeout: float) -> bool:
        """Wait at most `timeout` s for a command or a wake-up, then take what came; whether
        anything did."""
        wait_set = self._wait_set
        with ExitStack() as handles:
            handles.enter_context(self._subscription.handle)
            handles.enter_context(self._wake.handle)
            wait_set.clear_entities()
            wait_set.add_subscription(self._subscription.handle)
            wait_set.add_guard_condition(self._wake.handle)
            wait_set.wait(int(timeout * 1e9))
            woken = bool(wait_set.get_ready_entities('guard_condition'))
        return self.take() or woken

    def wake(self) -> None:
        """End a wait now (from any thread)."""
        self._wake.trigger()
