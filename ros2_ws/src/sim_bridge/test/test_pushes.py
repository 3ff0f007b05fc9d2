"""The person's pushes by the time they are due: superseded, let go, dropped at a reset,
and the lockstep's wait for the push that is due (pure, milliseconds)."""

import threading
import time

import numpy as np

from sim_bridge.pushes import PushQueue

MS = 1_000_000  # ns


def force(x: float) -> np.ndarray:
    return np.array([x, 0.0, 0.0])


def test_the_push_due_is_the_newest_one_due_until_it_is_too_old():
    queue = PushQueue(lockstep=True)
    queue.reset(100 * MS)
    assert not queue.add(100 * MS, force(9.0), np.zeros(3))  # due before the reset: dropped
    for due, x in ((130 * MS, 1.0), (140 * MS, 2.0), (150 * MS, 3.0)):
        assert queue.add(due, force(x), np.zeros(3))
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
    queue.add(40 * MS, force(1.0), np.zeros(3))
    assert queue.wait_until_due(40 * MS, 0.01, stop)        # the push due has come
    late = threading.Timer(0.05, lambda: queue.add(50 * MS, force(2.0), np.zeros(3)))
    late.start()
    assert queue.wait_until_due(50 * MS, 5.0, stop)         # waited for it
    assert queue.due(50 * MS, 100 * MS)[0][0] == 2.0
    assert not queue.wait_until_due(60 * MS, 0.02, stop)    # a miss: the pusher stopped
    assert queue.wait_until_due(70 * MS, 5.0, stop)         # not waited for again...
    queue.add(80 * MS, force(3.0), np.zeros(3))
    assert not queue.wait_until_due(90 * MS, 0.02, stop)    # ...until its next push


def test_a_wake_with_the_stop_set_ends_a_long_wait_at_once():
    queue, stop = PushQueue(lockstep=True), threading.Event()
    queue.reset(0)
    queue.add(40 * MS, force(1.0), np.zeros(3))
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
    queue.add(10 * MS, force(1.0), np.zeros(3))
    assert queue.wait_until_due(1000 * MS, 0.0, threading.Event())
