"""The person's pushes by the time they are due: superseded, let go, dropped at a reset,
and the lockstep's wait for the push that is due (pure, milliseconds)."""

import threading
import time

import numpy as np

from sim_bridge.pushes import PushQueue

MS = 1_000_000  # ns
DELAY = 30 * MS  # the sim's human_delay


def add(queue: PushQueue, due_ns: int, x: float) -> bool:
    """A push of `x` N along x due at `due_ns`, stamped DELAY before."""
    return queue.add(due_ns - DELAY, due_ns, force(x), np.zeros(3))


def force(x: float) -> np.ndarray:
    return np.array([x, 0.0, 0.0])


def test_the_push_due_is_the_newest_one_due_until_it_is_too_old():
    queue = PushQueue(lockstep=True)
    queue.reset(100 * MS)
    assert not add(queue, 129 * MS, 9.0)  # stamped before the reset: dropped
    for due, x in ((130 * MS, 1.0), (140 * MS, 2.0), (150 * MS, 3.0)):
        assert add(queue, due, x)
    assert queue.due(128 * MS, 100 * MS) is None            # none due yet
    assert queue.due(130 * MS, 100 * MS)[0][0] == 1.0
    assert queue.due(148 * MS, 100 * MS)[0][0] == 2.0
    assert queue.due(150 * MS, 100 * MS)[0][0] == 3.0
    assert queue.due(250 * MS, 100 * MS)[0][0] == 3.0       # 100 ms old: still held
    assert queue.due(252 * MS, 100 * MS) is None            # let go
    queue.reset(300 * MS)
    assert queue.due(330 * MS, 100 * MS) is None


def test_the_lockstep_waits_for_the_push_that_is_due_and_gives_up_on_a_silent_pusher():
    queue, stop = PushQueue(lockstep=True), threading.Event()
    queue.reset(0)
    assert queue.wait_until_due(50 * MS, 0.01, stop)        # no pushes yet: not waited for
    add(queue, 40 * MS, 1.0)
    assert queue.wait_until_due(40 * MS, 0.01, stop)        # the push due has come
    late = threading.Timer(0.05, lambda: add(queue, 50 * MS, 2.0))
    late.start()
    assert queue.wait_until_due(50 * MS, 5.0, stop)         # waited for it
    assert queue.due(50 * MS, 100 * MS)[0][0] == 2.0
    assert not queue.wait_until_due(60 * MS, 0.02, stop)    # a miss: the pusher stopped
    assert queue.wait_until_due(70 * MS, 5.0, stop)         # not waited for again...
    add(queue, 80 * MS, 3.0)
    assert not queue.wait_until_due(90 * MS, 0.02, stop)    # ...until its next push


def test_a_wake_with_the_stop_set_ends_a_long_wait_at_once():
    queue, stop = PushQueue(lockstep=True), threading.Event()
    queue.reset(0)
    add(queue, 40 * MS, 1.0)
    assert queue.newest_due_ns() == 40 * MS

    def shut_down():
        stop.set()
        queue.wake()
    threading.Timer(0.05, shut_down).start()
    began = time.monotonic()
    assert queue.wait_until_due(50 * MS, 30.0, stop)  # not a miss: the node is stopping
    assert time.monotonic() - began < 1.0


def test_on_the_wall_clock_nothing_is_waited_for():
    queue = PushQueue(lockstep=False)
    add(queue, 10 * MS, 1.0)
    assert queue.wait_until_due(1000 * MS, 0.0, threading.Event())


def test_a_push_stamped_before_the_reset_is_dropped_even_when_due_after_it():
    # The pusher's last tick before a reset goes out once it sees a later state: after the
    # reset. Due after it, it would land in the new episode or not by the middleware's
    # timing (the cause of a bench run that was not identical).
    queue, stop = PushQueue(lockstep=True), threading.Event()
    queue.reset(100 * MS)
    assert not queue.add(98 * MS, 128 * MS, force(1.0), np.zeros(3))
    assert queue.due(128 * MS, 100 * MS) is None
    assert queue.wait_until_due(140 * MS, 0.0, stop)  # nor does it make pushes flow
    assert queue.add(100 * MS, 130 * MS, force(2.0), np.zeros(3))  # the reset state's own
    assert queue.due(130 * MS, 100 * MS)[0][0] == 2.0
    queue.reset(200 * MS)  # without a delay (human_delay 0): due at the reset state itself
    assert queue.add(200 * MS, 200 * MS, force(3.0), np.zeros(3))
    assert queue.due(202 * MS, 100 * MS)[0][0] == 3.0
