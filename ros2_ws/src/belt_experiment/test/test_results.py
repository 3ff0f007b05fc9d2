"""The experiment's figures: Wilson intervals against published values, failure reasons,
table rows and correction sizes (pure, milliseconds)."""

import numpy as np
import pytest

from belt_experiment.results import (
    correction_size,
    correction_while_following,
    failure_reason,
    recorded_from_the_start,
    table_row,
    wilson_interval,
)


@pytest.mark.parametrize('successes, trials, low, high', [
    (0, 10, 0.0, 0.2775),     # the rule of three's neighbour: 0 of 10 still allows 28 %
    (5, 10, 0.2366, 0.7634),
    (9, 10, 0.5958, 0.9821),
    (10, 10, 0.7225, 1.0),
    (17, 20, 0.6396, 0.9476),
])
def test_wilson_interval_matches_the_published_values(successes, trials, low, high):
    assert wilson_interval(successes, trials) == pytest.approx((low, high), abs=5e-4)


def test_wilson_interval_at_all_or_no_successes_reaches_the_bound_exactly():
    # 10 of 10 once came out 0.9999999999999999: a negative error bar the report refused.
    for trials in range(1, 60):
        assert wilson_interval(trials, trials)[1] == 1.0
        assert wilson_interval(0, trials)[0] == 0.0


def test_wilson_interval_without_trials_says_nothing():
    assert wilson_interval(0, 0) == (0.0, 1.0)


def test_failure_reasons_name_what_went_wrong():
    seated = {'success': False, 'released': True, 'peak_tension_ok': True,
              'seated_target': True, 'loops_other': True, 'seated': True,
              'peak_tension_n': 20.0, 'tension_limit_n': 40.0,
              'max_height_off_groove_plane_m': 0.0}
    assert failure_reason('released', {**seated, 'success': True}) == ''
    assert failure_reason('refused: no path', seated) == 'refused: no path'
    assert failure_reason('released', {**seated, 'peak_tension_ok': False,
                                       'peak_tension_n': 51.3}) == \
        'peak tension 51.3 N reached the 40 N limit'
    assert failure_reason('released', {**seated, 'seated_target': False}) == \
        'not seated on the target pulley'
    assert failure_reason('released', {**seated, 'seated': False,
                                       'max_height_off_groove_plane_m': 0.0042}) == \
        'out of the groove plane by 4.2 mm'
    assert failure_reason('released', {**seated, 'caught_on_itself': True,
                                       'closest_strands_edges': [8, 71],
                                       'closest_strands_m': 0.00401}) == \
        'caught on itself (edges 8 and 71 4.0 mm apart)'
    assert failure_reason('released', {**seated, 'reason': 'simulation fault: non-finite '
                                       'state at 2.000 s'}) == \
        'simulation fault: non-finite state at 2.000 s'


def test_a_table_row_counts_successes_inside_the_band():
    episodes = [{'success': True, 'peak_tension_n': 20.0, 'seed': 3},
                {'success': True, 'peak_tension_n': 36.0, 'seed': 1},
                {'success': False, 'peak_tension_n': float('nan'), 'seed': 2}]
    row = table_row('bc_virtual', '(d)', episodes, force_upper=35.0)
    assert (row['episodes'], row['successes'], row['successes_within_force_band']) == (3, 2, 1)
    assert row['success_rate'] == pytest.approx(2 / 3)
    assert row['peak_tension_mean_n'] == pytest.approx(28.0)
    assert row['peak_tension_max_n'] == pytest.approx(36.0)
    assert row['seeds'] == [1, 2, 3]


def test_correction_size_is_rms_and_largest_in_millimetres():
    correction = np.array([[0.003, 0.0, 0.004], [0.0, 0.0, 0.0]])  # 5 mm, then none
    size = correction_size(correction)
    assert size['correction_max_mm'] == pytest.approx(5.0)
    assert size['correction_rms_mm'] == pytest.approx(np.sqrt(12.5))
    assert np.isnan(correction_size(np.zeros((0, 3)))['correction_rms_mm'])


def test_the_correction_is_measured_from_the_references_start_to_the_release():
    # A sample every 2 ms of sim time from 10 s to 20 s; 1 mm of correction from 12.004 s
    # to 18.0 s, 7 mm (recorded after the release) from there on.
    stamps = np.arange(10_000_000_000, 20_000_000_001, 2_000_000, dtype=np.int64)
    correction = np.zeros((len(stamps), 3))
    correction[:, 0] = np.where(stamps < 18_000_000_000, 0.001, 0.007)
    traces = {'correction_ns': stamps, 'correction': correction}
    # The episode's times as another cell's sim clock computes them, last bits apart.
    for start, release in ((12.004, 18.0), (12.004 + 3e-10, 18.0 - 3e-10),
                           (12.004 - 3e-10, 18.0 + 3e-10)):
        following = correction_while_following(traces, start, release)
        # 12.004 up to, not including, 18.0: 2998 steps.
        assert len(following) == 2998
        assert correction_size(following)['correction_max_mm'] == pytest.approx(1.0)


def test_a_bag_that_began_after_the_references_start_is_not_from_the_start():
    stamps = np.arange(12_004_000_000, 18_000_000_001, 2_000_000, dtype=np.int64)
    traces = {'correction_ns': stamps}
    assert recorded_from_the_start(traces, 12.004)
    assert recorded_from_the_start(traces, 12.004 - 3e-10)  # another cell's last bits
    assert recorded_from_the_start({'correction_ns': stamps[5:]}, 12.004)  # 10 ms late
    assert not recorded_from_the_start({'correction_ns': stamps[6:]}, 12.004)
    assert not recorded_from_the_start({'correction_ns': stamps[:0]}, 12.004)  # none at all
