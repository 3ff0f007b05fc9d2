"""The loop's timing figures (what /diagnostics and bench/controller.py report)."""

import numpy as np
import pytest

from hybrid_controller.loop_statistics import LoopStatistics, _quantile


def test_figures_cover_only_the_last_window_of_cycles():
    statistics = LoopStatistics(window=100)
    statistics.record(None, 0.005, True)  # the first cycle has no period
    for _ in range(99):
        statistics.record(0.0025, 0.004, True)  # a bad start, soon out of the window
    for index in range(100):
        late = index < 3  # 3 % of the window 1 ms late, and overran
        statistics.record(0.003 if late else 0.002, 0.0011 if late else 0.0001, late,
                          stepped=index >= 10)  # the first 10 % held
    summary = statistics.summary(0.002)
    assert summary['stepped_fraction'] == pytest.approx(0.9)
    assert summary['cycles'] == 200
    assert summary['overrun_fraction'] == pytest.approx(0.03)
    assert summary['compute_median_ms'] == pytest.approx(0.1)
    assert summary['jitter_p99_ms'] == pytest.approx(1.0)
    assert summary['rate_hz'] == pytest.approx(1.0 / np.mean([0.003] * 3 + [0.002] * 97))


def test_figures_before_the_first_period():
    statistics = LoopStatistics(window=10)
    assert statistics.summary(0.002)['cycles'] == 0
    statistics.record(None, 0.0002, False)
    summary = statistics.summary(0.002)
    assert summary['compute_median_ms'] == pytest.approx(0.2)
    assert summary['overrun_fraction'] == 0.0


def test_quantiles_match_numpy_percentiles():
    rng = np.random.default_rng(3)
    for size in (1, 2, 7, 1000, 30000):
        values = rng.exponential(1e-4, size)
        for q in (0.0, 0.5, 0.99, 1.0):
            assert _quantile(values, q) == pytest.approx(np.percentile(values, q * 100),
                                                         rel=1e-12)
