"""The control loop's timing figures, as /diagnostics and bench/controller.py report them
(pure: no rclpy)."""

from __future__ import annotations

import numpy as np

WINDOW = 30000  # cycles the loop figures on /diagnostics cover


class LoopStatistics:
    """The loop's timing over its last `WINDOW` cycles (60 s at 500 Hz).

    Ring buffers the loop thread writes in place: the summary (every second, on the executor
    thread) is then a few order statistics, where turning lists of 30 000 floats into arrays
    held the GIL, and so stalled the loop, for about 12 ms each time.
    """

    def __init__(self, window: int = WINDOW) -> None:
        self.periods = np.full(window, np.nan)  # s between cycle starts
        self.computes = np.full(window, np.nan)  # s from a cycle's start to its end
        self.overran = np.zeros(window, dtype=bool)  # ended after its slot
        self.stepped = np.zeros(window, dtype=bool)  # ran the law (not idle or holding)
        self.cycles = 0

    def record(self, period: float | None, compute: float, overran: bool,
               stepped: bool = True) -> None:
        index = self.cycles % len(self.computes)
        self.periods[index] = np.nan if period is None else period
        self.computes[index] = compute
        self.overran[index] = overran
        self.stepped[index] = stepped
        self.cycles += 1

    def summary(self, period: float) -> dict[str, float]:
        count = min(self.cycles, len(self.computes))
        if count == 0:
            return {'rate_hz': 0.0, 'jitter_p99_ms': 0.0, 'overrun_fraction': 0.0,
                    'compute_median_ms': 0.0, 'stepped_fraction': 0.0, 'cycles': 0}
        periods = self.periods[:count][~np.isnan(self.periods[:count])]
        if periods.size == 0:
            periods = np.full(1, period)
        # Order statistics by np.partition, which releases the GIL while it works (the
        # percentile functions hold it for most of their 0.8 ms, and stall the loop).
        return {'rate_hz': float(1.0 / periods.mean()),
                'jitter_p99_ms': _quantile(np.abs(periods - period), 0.99) * 1e3,
                'overrun_fraction': float(self.overran[:count].mean()),
                'compute_median_ms': _quantile(self.computes[:count], 0.5) * 1e3,
                'stepped_fraction': float(self.stepped[:count].mean()),
                'cycles': self.cycles}


def _quantile(values: np.ndarray, q: float) -> float:
    """The `q` quantile of `values`, linearly interpolated (as numpy's default)."""
    position = q * (len(values) - 1)
    below = int(position)
    above = min(below + 1, len(values) - 1)
    ordered = np.partition(values, (below, above))
    return float(ordered[below] + (position - below) * (ordered[above] - ordered[below]))
