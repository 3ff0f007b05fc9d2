"""Subscriptions whose messages a thread of the node's own waits for and takes.

rclpy's executor rebuilds its wait set in Python at every wake-up, over every entity of the
node (its parameter services among them), and hands a message over in several more steps:
for a 500 Hz input that machinery costs more than the callback. An inbox's subscriptions are
in a callback group the executor never runs (`TakenByThread`); one thread waits on them
with a small wait set of its own and takes each message itself, as rclpy's own
`wait_for_message` does (`belt_common.rclpy_internals`). A guard condition in the same wait
set lets another thread end a wait (a reset, a parameter change, the node's shutdown).

Thread use: `subscribe`, `unsubscribe_all`, `take` and `wait` belong to the thread that
takes (or to one thread before it starts); `wake` may be called from any thread.
"""

from __future__ import annotations

from collections.abc import Callable

from rclpy.guard_condition import GuardCondition
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.subscription import Subscription

from belt_common.rclpy_internals import SubscriptionWaitSet, take_all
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
            for message, _ in take_all(subscription, raw):
                callback(message)
                taken = True
        return taken

    def wait(self, timeout: float) -> bool:
        """Wait at most `timeout` s for a message on a waking subscription or a wake-up,
        then take what came (on every subscription); whether anything did."""
        _, woken = self._wait_set.wait(self._waking, timeout, (self._wake,))
        return self.take() or woken

    def wake(self) -> None:
        """End a wait now (from any thread)."""
        self._wake.trigger()

    def _new_wait_set(self) -> SubscriptionWaitSet:
        return SubscriptionWaitSet(self._node.context, len(self._waking), 1)
