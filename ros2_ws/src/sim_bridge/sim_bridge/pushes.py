"""The person's pushes on the tool, by the sim time they are due from (pure: no rclpy).

A push stamped t is due from t + `human_delay` (sim ns) until a newer push is due. One
stamped before the last reset's state is the episode before's, whenever it comes: the
pusher acts on a tick once it sees a later state, so its last ticks before a reset go out
after it (and one due after the reset would land in the new episode, or not, by the
middleware's timing). In the fast lockstep, once a push has come after the last reset,
the physics waits before each step until it holds a push due at or after that step: the
pusher's pushes come in stamp order, so one due later proves that every push due by then
has come. Times are integer ns, so the same comparisons come out the same in every
episode, at whatever sim time it runs.
"""

from __future__ import annotations

import threading
from collections import deque

import numpy as np


class PushQueue:
    """Pushes not yet superseded, shared by the executor (adds) and the physics thread."""

    def __init__(self, lockstep: bool) -> None:
        self.lockstep = lockstep
        self._lock = threading.Lock()
        self._arrived = threading.Event()
        self._pushes: deque[tuple[int, np.ndarray, np.ndarray]] = deque()  # due ns, f, tau
        self._flowing = False  # lockstep: pushes came since the reset
        self._reset_ns = 0

    def reset(self, reset_ns: int) -> None:
        """A reset at `reset_ns`: pushes from before it are dropped, none is waited for."""
        with self._lock:
            self._pushes.clear()
            self._flowing = False
            self._reset_ns = reset_ns
        self._arrived.set()  # ends a wait on a step from before the reset

    def add(self, stamp_ns: int, due_ns: int, force: np.ndarray, torque: np.ndarray) -> bool:
        """A push stamped `stamp_ns`, due from `due_ns` (base frame); False, dropped, if
        stamped before the last reset's state."""
        with self._lock:
            if stamp_ns < self._reset_ns:
                return False
            self._pushes.append((due_ns, force, torque))
            self._flowing = self.lockstep
        self._arrived.set()
        return True

    def wake(self) -> None:
        """End a wait now (the node's shutdown: `wait_until_due` then sees its stop)."""
        self._arrived.set()

    def newest_due_ns(self) -> int | None:
        """When the newest push held is due (None: none since the reset)."""
        with self._lock:
            return self._pushes[-1][0] if self._pushes else None

    def due(self, step_ns: int, timeout_ns: int) -> tuple[np.ndarray, np.ndarray] | None:
        """(force, torque) due at `step_ns`, or None (none due, or the one due is more than
        `timeout_ns` old: the person let go)."""
        with self._lock:
            pushes = self._pushes
            while len(pushes) > 1 and pushes[1][0] <= step_ns:
                pushes.popleft()  # superseded by a newer push that is due
            push = pushes[0] if pushes and pushes[0][0] <= step_ns else None
        if push is None or step_ns - push[0] > timeout_ns:
            return None
        return push[1], push[2]

    def wait_until_due(self, step_ns: int, timeout_s: float, stop: threading.Event) -> bool:
        """Lockstep, once pushes flow: wait until every push due by `step_ns` has come (at
        most `timeout_s` of wall time). False on a timeout: the pusher stopped, and is not
        waited for again until its next push."""
        while True:
            with self._lock:
                if not self._flowing or (self._pushes and self._pushes[-1][0] >= step_ns):
                    return True
                self._arrived.clear()
            if stop.is_set():
                return True
            if not self._arrived.wait(timeout_s):
                with self._lock:
                    self._flowing = False
                return False
