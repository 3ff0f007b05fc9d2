"""Path metrics against small cases worked out by hand."""

import numpy as np
import pytest

from bc_policy import metrics
from bc_policy.tool_path import resample_by_arc_length


def test_parallel_lines_one_apart():
    a = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    b = a + [0.0, 1.0]
    # Matching i with i is optimal for both: three distances of 1.
    assert metrics.dtw(a, b) == pytest.approx(3.0)
    assert metrics.discrete_frechet(a, b) == pytest.approx(1.0)
    assert metrics.rmse(a, b) == pytest.approx(1.0)


def test_a_point_inserted_midway():
    a = np.array([[0.0, 0.0], [1.0, 0.0]])
    b = np.array([[0.0, 0.0], [0.5, 0.0], [1.0, 0.0]])
    # b's middle point must be matched to a point of a, 0.5 from either: DTW 0 + 0.5 + 0.
    assert metrics.dtw(a, b) == pytest.approx(0.5)
    assert metrics.discrete_frechet(a, b) == pytest.approx(0.5)
    # The same line: after arc-length resampling the points coincide.
    assert metrics.rmse(a, b) == pytest.approx(0.0, abs=1e-12)


def test_one_dimensional_sequences():
    # a = 0 1 2, b = 0 2: DTW matches (0,0) (1,0 or 2) (2,2) -> 1; Frechet 1.
    a = np.array([[0.0], [1.0], [2.0]])
    b = np.array([[0.0], [2.0]])
    assert metrics.dtw(a, b) == pytest.approx(1.0)
    assert metrics.discrete_frechet(a, b) == pytest.approx(1.0)
    # A walk there and back against one that stays: Frechet = the farthest point, 3.
    c = np.array([[0.0], [3.0], [0.0]])
    d = np.array([[0.0], [0.0]])
    assert metrics.discrete_frechet(c, d) == pytest.approx(3.0)
    assert metrics.dtw(c, d) == pytest.approx(3.0)


def test_metrics_are_symmetric_and_zero_on_identical_paths():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(17, 3)), rng.normal(size=(11, 3))
    for metric in (metrics.dtw, metrics.discrete_frechet, metrics.rmse):
        assert metric(a, b) == pytest.approx(metric(b, a))
        assert metric(a, a) == pytest.approx(0.0, abs=1e-12)
    # Frechet bounds the largest matched distance from below as DTW sums them.
    assert metrics.discrete_frechet(a, b) <= metrics.dtw(a, b)


def test_frechet_and_dtw_agree_with_the_full_table():
    """The anti-diagonal recurrences give what the textbook double loop gives."""
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=(9, 2)), rng.normal(size=(6, 2))
    d = np.linalg.norm(a[:, None] - b[None], axis=2)
    dtw_table, frechet_table = np.full((10, 7), np.inf), np.full((10, 7), np.inf)
    dtw_table[0, 0] = frechet_table[0, 0] = 0.0
    for i in range(1, 10):
        for j in range(1, 7):
            dtw_table[i, j] = d[i - 1, j - 1] + min(dtw_table[i - 1, j], dtw_table[i, j - 1],
                                                    dtw_table[i - 1, j - 1])
            previous = min(frechet_table[i - 1, j], frechet_table[i, j - 1],
                           frechet_table[i - 1, j - 1])
            frechet_table[i, j] = max(d[i - 1, j - 1], previous)
    assert metrics.dtw(a, b) == pytest.approx(dtw_table[9, 6])
    assert metrics.discrete_frechet(a, b) == pytest.approx(frechet_table[9, 6])


def test_rmse_compares_by_arc_length_not_by_sample_index():
    # The same straight segment sampled densely at one end: equal after resampling.
    a = np.column_stack([np.linspace(0.0, 1.0, 11), np.zeros(11)])
    b = np.column_stack([np.array([0.0, 0.01, 0.02, 0.03, 0.5, 1.0]), np.zeros(6)])
    assert metrics.rmse(a, b) == pytest.approx(0.0, abs=1e-12)
    # An L of legs 1 and 1 resampled to 3 points: the corner is the middle one.
    corner = resample_by_arc_length(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]), 3)
    np.testing.assert_allclose(corner, [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    # Offsetting a path by (3, 4) gives RMSE 5.
    assert metrics.rmse(a, a + [3.0, 4.0]) == pytest.approx(5.0)


def test_compare_reports_millimetres():
    a = np.column_stack([np.linspace(0.0, 0.1, 50), np.zeros(50), np.zeros(50)])
    result = metrics.compare(a, a + [0.0, 0.002, 0.0])
    assert result['rmse_mm'] == pytest.approx(2.0)
    assert result['frechet_mm'] == pytest.approx(2.0)
    assert result['dtw_mm_per_point'] == pytest.approx(2.0)


def test_bad_paths_are_refused():
    with pytest.raises(ValueError, match='NaN'):
        metrics.dtw(np.array([[0.0, np.nan]]), np.zeros((2, 2)))
    with pytest.raises(ValueError, match='dimensions'):
        metrics.discrete_frechet(np.zeros((2, 2)), np.zeros((2, 3)))
    with pytest.raises(ValueError, match=r'\(n, d\)'):
        metrics.rmse(np.zeros(3), np.zeros((2, 3)))
