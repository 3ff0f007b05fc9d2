"""Subscriptions whose messages a thread of the node's own waits for and takes.

rclpy's executor rebuilds its wait set in Python at every wake-up, over every entity of the
node (its parameter services among them), and hands a message over in several more steps.
For a 500 Hz input that machinery cost more than the callback: the sim's executor thread
took 30 % of its CPU handing the controller's commands to the physics thread, and half of
the simulated operator's CPU went to its executor. An inbox's subscriptions are in a
callback group the executor never runs (`TakenByThread`); one thread waits on them with a
small wait set of its own and takes each message itself (`take_message`, as rclpy's own
`wait_for_message` does). A guard condition in the same wait set lets another thread end a
wait (a reset, a parameter change, the node's shutdown).

Thread use: `subscribe`, `unsubscribe_all`, `take` and `wait` belong to the thread that
takes (or to one thread before it starts); `wake` may be called from any thread.
"""

from __future__ import annotations

from collections.abc import Callable
from contextlib import ExitStack

from rclpy.guard_condition import GuardCondition
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.subscription import Subscription

from belt_common.taken_by_thread import TakenByThread


class Inbox:
    """Messages of the subscriptions made through it, each handed to its callback in the
    thread that takes them: per `take`, each subscription's waiting messages in order, the
    subscriptions in the order they were made."""

    def __init__(self, node: Node) -> None:
        self._node = node
        self._group = TakenByThread()
        self._wake = GuardCondition(None, self._group, context=node.context)
        self._inputs: list[tuple[Subscription, Callable, bool]] = []
        self._waking: list[Subscription] = []  # those whose messages end a wait
        self._wait_set = self._new_wait_set()

    def subscribe(self, message_type: type, topic: str, qos: QoSProfile,
                  callback: Callable, wakes: bool = True, raw: bool = False) -> Subscription:
        """A subscription whose messages go to `callback`. `wakes` False: its messages do
        not end a wait, they are taken with the next ones that do (an input read only
        together with another one: one wake-up instead of several). `raw`: the callback
        gets the serialized message (CDR bytes), not rclpy's message object."""
        # The executor never calls the subscription's own callback: it never runs the group.
        subscription = self._node.create_subscription(message_type, topic, lambda _: None,
                                                      qos, callback_group=self._group,
                                                      raw=raw)
        self._inputs.append((subscription, callback, raw))
        if wakes:
            self._waking.append(subscription)
        self._wait_set = self._new_wait_set()
        return subscription

    def unsubscribe_all(self) -> None:
        """Destroy every subscription (what waited in them is dropped)."""
        for subscription, _, _ in self._inputs:
            self._node.destroy_subscription(subscription)
        self._inputs, self._waking = [], []
        self._wait_set = self._new_wait_set()

    def take(self) -> bool:
        """Hand every message waiting over to its callback; whether there was one."""
        taken = False
        for subscription, callback, raw in self._inputs:
            while True:
                with subscription.handle:
                    result = subscription.handle.take_message(subscription.msg_type, raw)
                if result is None:
                    break
                callback(result[0])
                taken = True
        return taken

    def wait(self, timeout: float) -> bool:
        """Wait at most `timeout` s for a message on a waking subscription or a wake-up,
        then take what came (on every subscription); whether anything did."""
        wait_set = self._wait_set
        with ExitStack() as handles:
            wait_set.clear_entities()
            for subscription in self._waking:
                handles.enter_context(subscription.handle)
                wait_set.add_subscription(subscription.handle)
            handles.enter_context(self._wake.handle)
            wait_set.add_guard_condition(self._wake.handle)
            wait_set.wait(int(timeout * 1e9))
            woken = bool(wait_set.get_ready_entities('guard_condition'))
        return self.take() or woken

    def wake(self) -> None:
        """End a wait now (from any thread)."""
        self._wake.trigger()

    def _new_wait_set(self):
        return _rclpy.WaitSet(len(self._waking), 1, 0, 0, 0, 0, self._node.context.handle)
