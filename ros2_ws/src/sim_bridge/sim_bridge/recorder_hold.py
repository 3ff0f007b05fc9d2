"""The fast-mode lockstep's wait for recorders (pure: no rclpy).

A recorder on sim time reports its progress, the sim time of the newest /clock it has
taken out of its subscriptions (`demo_recorder`'s `~/progress`). Before each step the sim
asks `RecorderHold.wait`: if the recorder is more than `window_ns` of sim time behind, the
step waits until it is back within half the window (so a slow recorder paces the lockstep in
strides, not one wake-up per step). Nothing is lost while it waits: the recorder's
subscription queues and the publishers' histories hold several windows.

A recorder that reports nothing is not waited for (none running, or idle between episodes:
at a stop it reports the largest time, which is never behind). One that stops reporting in
the middle of an episode (it died) is waited for at most `timeout_s` of wall time from its
last report, and then no more until it reports again.
"""

from __future__ import annotations

import threading
import time


class RecorderHold:

    def __init__(self, window_ns: int, timeout_s: float) -> None:
        self.window_ns = int(window_ns)
        self.timeout_s = float(timeout_s)
        self.waits = 0            # steps that waited
        self.waited_s = 0.0       # wall time waited, in total
        self.longest_s = 0.0      # the longest single wait
        self.timeouts = 0         # waits ended by a silent recorder
        self._progress_ns: int | None = None
        self._reported = -float('inf')  # monotonic time of the last report
        self._engaged = False
        self._changed = threading.Condition()

    def report(self, progress_ns: int) -> None:
        """A progress report arrived (from the recorder's subscription callback)."""
        with self._changed:
            self._progress_ns = int(progress_ns)
            self._reported = time.monotonic()
            self._engaged = True
            self._changed.notify_all()

    def reset_statistics(self) -> None:
        self.waits, self.waited_s, self.longest_s, self.timeouts = 0, 0.0, 0.0, 0

    def behind(self, sim_time_ns: int) -> bool:
        progress = self._progress_ns
        return self._engaged and progress is not None and \
            sim_time_ns - progress > self.window_ns

    def wait(self, sim_time_ns: int, stop: threading.Event | None = None) -> float:
        """Before stepping to `sim_time_ns`: wait while the recorder is too far behind.

        Returns the wall seconds waited (0 when it was not behind). Ends early on `stop`.
        """
        if not self.behind(sim_time_ns):
            return 0.0
        began = time.monotonic()
        resume_ns = sim_time_ns - self.window_ns // 2
        with self._changed:
            while self._progress_ns < resume_ns and not (stop is not None and stop.is_set()):
                silent = time.monotonic() - self._reported
                if silent >= self.timeout_s:
                    self._engaged = False  # until it reports again
                    self.timeouts += 1
                    break
                self._changed.wait(min(0.05, self.timeout_s - silent))
        waited = time.monotonic() - began
        self.waits += 1
        self.waited_s += waited
        self.longest_s = max(self.longest_s, waited)
        return waited

    def wake(self) -> None:
        """End a wait now (the sim is stopping)."""
        with self._changed:
            self._changed.notify_all()
