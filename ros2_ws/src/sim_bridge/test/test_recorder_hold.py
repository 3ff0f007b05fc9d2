"""The fast-mode lockstep's wait for a recorder (no rclpy): when, how long, and never for
a recorder that is idle or gone."""

import threading
import time

from sim_bridge.recorder_hold import RecorderHold

MS = 1_000_000  # ns
RELEASED_NS = (2 ** 31 - 1) * 1_000_000_000  # what demo_recorder's intake reports at a stop


def test_no_recorder_or_one_within_the_window_is_not_waited_for():
    hold = RecorderHold(window_ns=500 * MS, timeout_s=1.0)
    assert hold.wait(10_000 * MS) == 0.0  # nobody reported: nothing to wait for
    hold.report(9_600 * MS)
    assert hold.wait(10_000 * MS) == 0.0  # 400 ms behind, the window is 500
    assert hold.waits == 0


def test_a_recorder_too_far_behind_holds_the_step_until_it_is_within_half_the_window():
    hold = RecorderHold(window_ns=500 * MS, timeout_s=5.0)
    hold.report(1_000 * MS)
    progress = []

    def recorder():  # catches up 100 ms of sim time every 20 ms of wall time
        for k in range(1, 12):
            time.sleep(0.02)
            hold.report((1_000 + 100 * k) * MS)
            progress.append((time.monotonic(), (1_000 + 100 * k) * MS))

    thread = threading.Thread(target=recorder)
    thread.start()
    waited = hold.wait(2_000 * MS)  # 1 s behind
    resumed = time.monotonic()
    thread.join()
    # It resumed on the report that brought the recorder within 250 ms (1750 ms reached).
    first_within = next(t for t, p in progress if p >= 1_750 * MS)
    assert abs(resumed - first_within) < 0.015
    assert 0.12 < waited < 0.4 and hold.waits == 1 and hold.timeouts == 0
    assert hold.longest_s == hold.waited_s == waited


def test_a_recorder_that_falls_silent_is_waited_for_only_until_the_timeout():
    hold = RecorderHold(window_ns=100 * MS, timeout_s=0.2)
    hold.report(0)
    began = time.monotonic()
    assert 0.15 < hold.wait(1_000 * MS) < 0.35 and hold.timeouts == 1
    assert time.monotonic() - began < 0.4
    assert hold.wait(2_000 * MS) == 0.0  # no longer waited for ...
    hold.report(1_950 * MS)              # ... until it reports again
    assert hold.behind(2_100 * MS) and not hold.behind(2_000 * MS)


def test_the_release_at_a_stop_and_the_sim_stopping_end_the_wait():
    hold = RecorderHold(window_ns=100 * MS, timeout_s=10.0)
    hold.report(0)
    threading.Timer(0.05, hold.report, args=(RELEASED_NS,)).start()
    assert 0.03 < hold.wait(1_000 * MS) < 0.5
    assert not hold.behind(10 ** 6 * MS)  # released: never behind, until the next episode
    hold.report(0)
    stop = threading.Event()
    threading.Timer(0.05, lambda: (stop.set(), hold.wake())).start()
    assert hold.wait(1_000 * MS, stop) < 0.5
    hold.reset_statistics()
    assert (hold.waits, hold.waited_s, hold.timeouts) == (0, 0.0, 0)
