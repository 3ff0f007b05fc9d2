"""The parts of rclpy's non-public API the project relies on, in one place.

rclpy's public API has no call for these; each is used the way rclpy's own code uses it
(`rclpy.wait_for_message`, the executor, the time source). belt_common/test/
test_rclpy_internals.py pins every behaviour relied on here, so an rclpy upgrade that
changes one fails there, by name, before any node misbehaves.

- `SubscriptionWaitSet`: a small wait set of a thread's own over a few subscriptions and
  guard conditions (the executor rebuilds its wait set over every entity of the node at
  each wake-up, which a 500 Hz input cannot afford).
- `take_all` / `take_one`: take a subscription's waiting messages directly.
- `message_lost_events`: the DDS message-lost status of a subscription, to poll.
- `detach_clock_topic`: stop a node's time source from taking /clock.
- `parameter_overrides`: the parameter values a node was started with (files and `-p`).
- `RCLError`: the error of a failed rcl call (the C layer's).
"""

from __future__ import annotations

from collections.abc import Sequence
from contextlib import ExitStack
from typing import Any

from rclpy.context import Context
from rclpy.event_handler import QoSSubscriptionEventType, UnsupportedEventTypeError
from rclpy.guard_condition import GuardCondition
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.subscription import Subscription

RCLError = _rclpy.RCLError


class SubscriptionWaitSet:
    """A wait set for at most `subscriptions` subscriptions and `guard_conditions` guard
    conditions, reused from wait to wait (one thread's own: not thread-safe)."""

    def __init__(self, context: Context, subscriptions: int, guard_conditions: int = 0) -> None:
        self._capacity = (subscriptions, guard_conditions)
        self._wait_set = _rclpy.WaitSet(subscriptions, guard_conditions, 0, 0, 0, 0,
                                        context.handle)

    def wait(self, subscriptions: Sequence[Subscription], timeout: float,
             guard_conditions: Sequence[GuardCondition] = ()) -> tuple[bool, bool]:
        """Block at most `timeout` s until one of `subscriptions` has a message or one of
        `guard_conditions` is triggered; (a subscription is ready, a guard was triggered)."""
        if len(subscriptions) > self._capacity[0] or len(guard_conditions) > self._capacity[1]:
            raise ValueError(f'{len(subscriptions)} subscriptions and {len(guard_conditions)} '
                             f'guard conditions do not fit a wait set for {self._capacity}')
        wait_set = self._wait_set
        with ExitStack() as handles:
            wait_set.clear_entities()
            for subscription in subscriptions:
                handles.enter_context(subscription.handle)
                wait_set.add_subscription(subscription.handle)
            for guard in guard_conditions:
                handles.enter_context(guard.handle)
                wait_set.add_guard_condition(guard.handle)
            wait_set.wait(int(max(timeout, 0.0) * 1e9))
            return (bool(wait_set.get_ready_entities('subscription')),
                    bool(wait_set.get_ready_entities('guard_condition')))


def take_one(subscription: Subscription, raw: bool) -> tuple[Any, dict] | None:
    """The oldest waiting message (CDR bytes when `raw`) with its info, or None."""
    with subscription.handle:
        return subscription.handle.take_message(subscription.msg_type, raw)


def take_all(subscription: Subscription, raw: bool) -> list[tuple[Any, dict]]:
    """Every waiting message (CDR bytes when `raw`) with its info, oldest first."""
    taken = []
    with subscription.handle:
        take = subscription.handle.take_message
        while (result := take(subscription.msg_type, raw)) is not None:
            taken.append(result)
    return taken


def message_lost_events(subscription: Subscription):
    """A handle on the subscription's message-lost status (`with handle:` then
    `handle.take_event()` gives the counts, `destroy_when_not_in_use()` ends it), or None
    where the middleware does not report it. Polled rather than given to the executor as
    an event handler: every entity in the executor's wait set costs it at each wake-up."""
    try:
        with subscription.handle:
            return _rclpy.EventHandle(subscription.handle,
                                      QoSSubscriptionEventType.RCL_SUBSCRIPTION_MESSAGE_LOST)
    except UnsupportedEventTypeError:
        return None


def detach_clock_topic(node: Node) -> None:
    """With use_sim_time: stop the node's time source from taking /clock. The clock stays
    on ROS time at the last /clock heard and moves only when the node sets it."""
    node._time_source.detach_node()


def parameter_overrides(node: Node) -> dict[str, Any]:
    """The node's parameter overrides by name (parameter files and `-p`, as rcl parsed
    them, including those for parameters it never declares): name -> rclpy Parameter."""
    return dict(node._parameter_overrides)
