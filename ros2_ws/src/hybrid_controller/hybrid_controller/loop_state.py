"""What the control loop is asked to do and what it is doing (pure: no rclpy).

The executor's callbacks (services, the reference subscription, parameters) hand the loop
thread `Request`s and the newest reference through `Requests`; the loop thread alone keeps
`LoopStateMachine`: the reference it follows, the user's hold and the faults, and its
`LoopState`, whose text /diagnostics shows.

Hold semantics: a latched fault (a force beyond its limit, a reference jump, a refused start,
a failed cycle) holds until `start` or `resume`; an input fault (stale, NaN, wrongly sized)
holds only while it lasts; a user's hold until `resume` or `start`.
"""

from __future__ import annotations

import threading
from enum import Enum, auto
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from hybrid_controller.reference import ToolReference


class Request(Enum):
    START = auto()        # follow the newest reference from its start
    STOP = auto()         # drop the reference and hold where the arm is
    HOLD = auto()         # freeze the reference time where it is
    RESUME = auto()       # let the reference time run again and clear a latched fault
    RECONFIGURE = auto()  # take the new gains, payload and safety limits


class LoopState(Enum):
    """What the loop is doing, as /diagnostics says it (the value is the text)."""
    WAITING = 'waiting for /joint_states'  # before the first cycle
    IDLE = 'idle: no reference'
    STARTING = 'holding until the reference starts'  # a reference stamped in the future
    FOLLOWING = 'following'
    AT_END = 'at the reference end'        # following, the reference time past its end
    HOLDING = 'holding'                    # with a reason

    def text(self, reason: str) -> str:
        return f'{self.value}: {reason}' if self is LoopState.HOLDING else self.value


class Requests:
    """The hand-over from the executor's callbacks to the loop thread, under one lock.

    The callbacks only ever add requests, so the loop thread may peek at `pending` without
    the lock (an empty list: nothing to do this cycle) and takes them all at once.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.pending: list[Request] = []
        self.reference: ToolReference | None = None  # the newest one received
        self.start_time: float | None = None  # when to start following it (loop clock, s)

    def put(self, request: Request) -> None:
        with self._lock:
            self.pending.append(request)

    def put_reference(self, reference: ToolReference, start: bool,
                      start_time: float | None = None) -> None:
        """A new reference to follow on the next `START` (and, with `start`, that request),
        from `start_time` on the loop's clock (None: at once)."""
        with self._lock:
            self.reference, self.start_time = reference, start_time
            if start:
                self.pending.append(Request.START)

    def take(self) -> tuple[list[Request], ToolReference | None, float | None]:
        """The requests in the order they came, the newest reference and its start time."""
        with self._lock:
            requests, self.pending = self.pending, []
            return requests, self.reference, self.start_time

    def put_back(self, requests: list[Request]) -> None:
        """Requests the loop cannot act on yet, to be taken again before any newer one."""
        with self._lock:
            self.pending[:0] = requests


class LoopStateMachine:
    """The reference the loop follows, holds and faults; owned by the loop thread.

    The executor thread reads `state`, `reason` and `hold_reason()` for /diagnostics. The
    loop writes a hold's reason before its state, so that a reader that sees `HOLDING` sees
    the reason of this hold or a newer one.
    """

    def __init__(self) -> None:
        self.state = LoopState.WAITING
        self.reason = ''                  # why, while HOLDING
        self.following: ToolReference | None = None
        self.start_time: float | None = None  # loop clock (s) at which `following` starts
        self.reference_time = 0.0         # s along `following`
        self.previous_position: np.ndarray | None = None  # the reference one cycle ago
        self.held_by_user = False
        self.latched_fault: str | None = None  # holds until start or resume
        self.input_fault: str | None = None    # holds while it lasts

    @property
    def held(self) -> bool:
        """Whether the reference time stands still (the user's hold or a latched fault)."""
        return self.held_by_user or self.latched_fault is not None

    def hold_reason(self) -> str:
        return self.latched_fault or self.input_fault or (
            'on request' if self.held_by_user else '')

    def start(self, reference: ToolReference, start_time: float | None = None) -> None:
        """Follow `reference` from its start (at `start_time` on the loop's clock, None: at
        once); clears the user's hold and a latched fault."""
        self.following, self.reference_time, self.previous_position = reference, 0.0, None
        self.start_time = start_time
        self.latched_fault, self.held_by_user = None, False

    def before_start(self, now: float) -> bool:
        """Whether the followed reference is due later: the arm holds until then."""
        if self.start_time is None or now >= self.start_time:
            return False
        self.state = LoopState.STARTING
        return True

    def starting_now(self) -> bool:
        """Whether this is the first cycle of a reference started with a start time (one
        that was due, and has not begun yet)."""
        if self.start_time is None:
            return False
        self.start_time = None  # begun
        return True

    def stop(self) -> None:
        self.following = None

    def hold(self) -> None:
        self.held_by_user = True

    def resume(self) -> None:
        self.held_by_user, self.latched_fault = False, None

    def drop(self, reason: str) -> None:
        """Stop following, and hold for `reason` until the next start or resume."""
        self.following = None
        self.fault(reason, latched=True)

    def fault(self, reason: str, latched: bool) -> None:
        """Hold this cycle for `reason`; `latched`: until the next start or resume."""
        if latched:
            self.latched_fault = reason
        self._holding(reason)

    def idle(self) -> None:
        """A cycle without a reference to follow."""
        if self.latched_fault is None:
            self.state = LoopState.IDLE
        else:
            self._holding(self.latched_fault)

    def stand_still(self) -> None:
        """A cycle held by the user or a latched fault."""
        self._holding(self.latched_fault or 'on request')

    def advance(self, position: np.ndarray, finished: bool, period: float) -> None:
        """A cycle that followed the reference at `position`; on to the next one."""
        self.previous_position = position
        self.reference_time += period
        self.state = LoopState.AT_END if finished else LoopState.FOLLOWING

    def _holding(self, reason: str) -> None:
        self.reason = reason
        self.state = LoopState.HOLDING
