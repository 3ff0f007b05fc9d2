"""The robot's current configuration from /joint_states, for nodes that ask now and then."""

from __future__ import annotations

import math
import threading
import time

import numpy as np
from rclpy import ok as context_ok
from rclpy.node import Node

from belt_common.qos import STATE_SUBSCRIBER_QOS

# How long a request without a start waits for a node's first /joint_states. Right after
# start-up, discovery on a loaded 2-core machine took over 2 s (seen in CI).
FIRST_JOINT_STATE_WAIT = 5.0  # s


class JointStateMonitor:
    """The newest finite /joint_states of a node, in the robot's joint order, and its age.

    For nodes that need "the robot's current configuration" now and then (the planner's and
    the policy's requests without a start); the 500 Hz controller reads its own. The node
    subscribes at the first `current()`, not before: in rclpy a 500 Hz subscription kept
    an idle node at a quarter of a core, and a node that is always given its start (as in
    the experiment) never needs it.
    """

    def __init__(self, node: Node, joint_names: tuple[str, ...], callback_group=None) -> None:
        self.joint_names = tuple(joint_names)
        self.q: np.ndarray | None = None
        self.received = -math.inf   # monotonic time of the newest sample
        self._node, self._callback_group = node, callback_group
        self._subscribed = False
        self._subscribing = threading.Lock()  # requests of a multi-threaded node: one subscribes

    def _subscribe(self) -> None:
        from sensor_msgs.msg import JointState
        with self._subscribing:
            if not self._subscribed:
                self._node.create_subscription(JointState, '/joint_states', self._on_message,
                                               STATE_SUBSCRIBER_QOS,
                                               callback_group=self._callback_group)
                self._subscribed = True

    def _on_message(self, message) -> None:
        try:
            q = np.array([message.position[list(message.name).index(name)]
                          for name in self.joint_names], dtype=float)
        except (ValueError, IndexError):
            return  # not this robot's joints
        if np.all(np.isfinite(q)):
            self.q, self.received = q, time.monotonic()

    def current(self, max_age: float = 1.0, wait: float = 0.0) -> np.ndarray:
        """The current configuration; LookupError saying why there is none.

        `wait` s are granted for a first sample (at the first call, which subscribes, or
        right after start-up; the subscription must then run in its own callback group of a
        multi-threaded executor).
        """
        if not self._subscribed:
            self._subscribe()
        deadline = time.monotonic() + wait
        while self.q is None and time.monotonic() < deadline and context_ok():
            time.sleep(0.01)  # (not past a shutdown: the node is stopping)
        if self.q is None:
            raise LookupError('no /joint_states received' + (f' within {wait:.0f} s'
                                                              if wait else ' yet'))
        age = time.monotonic() - self.received
        if age > max_age:
            raise LookupError(f'the last /joint_states is {age:.1f} s old')
        return self.q.copy()
