"""The client's results, timing and errors: what the graph's JSON answers become, when an
episode releases and holds, and what an error's message says (pure, milliseconds)."""

import dataclasses
import math
from pathlib import Path

import pytest

from belt_client.errors import CellError, CellTimeout, NodeDied, PathRefused, ServiceFailed
from belt_client.graph_names import node_of
from belt_client.results import (
    EpisodeResult,
    Evaluation,
    FollowResult,
    RecordingReport,
    ResetResult,
)
from belt_client.timing import EpisodeTiming, milliseconds, release_and_hold


def test_a_reset_answer_becomes_a_reset_result():
    reset = ResetResult.from_answer(7301, {'truth': {'seed': 7301, 'rest_length_m': 0.59},
                                           'sim_time_s': 12.004})
    assert (reset.seed, reset.sim_time_s, reset.truth['rest_length_m']) == (7301, 12.004, 0.59)
    with pytest.raises(dataclasses.FrozenInstanceError):
        reset.sim_time_s = 0.0


def test_an_evaluation_keeps_every_figure_and_names_the_verdict():
    metrics = {'success': 0, 'peak_tension_n': 31.5, 'seated': False}
    evaluation = Evaluation.from_metrics(metrics)
    assert evaluation.success is False and evaluation.peak_tension_n == 31.5
    assert evaluation.metrics is metrics
    assert math.isnan(Evaluation.from_metrics({'success': True}).peak_tension_n)


def test_a_recorder_report_names_its_bag():
    answer = {'bag': '/run/bags/x/episode_1', 'complete': True, 'topics': {}}
    report = RecordingReport.from_answer(answer)
    assert report.bag == Path('/run/bags/x/episode_1') and report.complete
    assert report.report is answer


def episode(success: bool, followed: bool) -> EpisodeResult:
    return EpisodeResult(ResetResult(1, 10.0, {}), FollowResult(12.0, 0.0, 13.0, 14.0),
                         Evaluation(success, 20.0, {}), RecordingReport(Path('b'), True, {}),
                         followed)


def test_an_episode_succeeds_only_when_a_path_was_followed_and_the_belt_seated():
    assert episode(True, True).success
    assert not episode(True, False).success  # the belt seated without a path: not a success
    assert not episode(False, True).success


def test_release_and_hold_come_in_whole_milliseconds_after_the_reference():
    timing = EpisodeTiming(settle_before_release=1.0, settle_after_release=1.0)
    release_at, hold_at = release_and_hold(12.004, 5.2305, timing)
    assert release_at == pytest.approx(12.004 + 6.231, abs=1e-12)
    assert hold_at == pytest.approx(release_at + 1.0, abs=1e-12)
    # 3 ms is 3 ms, not 4, although 0.003 * 1000 is 3.0000000000000004.
    assert milliseconds(0.003) == 0.003 and milliseconds(0.0031) == 0.004
    assert release_and_hold(2.0, 0.0, timing) == (3.0, 4.0)  # no reference: settles alone


@pytest.mark.parametrize('field, value', [('wall_timeout', -1.0),
                                          ('settle_before_release', math.nan),
                                          ('service_timeout', math.inf),
                                          ('settle_after_release', '1')])
def test_bad_timings_are_refused_naming_the_field(field, value):
    with pytest.raises(ValueError, match=f'EpisodeTiming.{field} must be a finite number'):
        EpisodeTiming(**{field: value})


def test_errors_say_what_failed_and_which_log_to_read():
    error = CellTimeout('/sim/held after 12.000 s: nothing after 180 s', 'sim',
                        Path('logs/sim.log'))
    assert str(error) == ('/sim/held after 12.000 s: nothing after 180 s (see the log of '
                          'node sim: logs/sim.log)')
    assert (error.node, error.log) == ('sim', Path('logs/sim.log'))
    assert str(ServiceFailed('/sim/reset: no world', 'sim')) == \
        '/sim/reset: no world (see the log of node sim)'
    # A node's death says it all already (Graph.check names the node, its exit and its log).
    died = NodeDied('node sim was killed by signal 9 (log: logs/sim.log)')
    assert str(died) == 'node sim was killed by signal 9 (log: logs/sim.log)'
    for kind in (NodeDied, CellTimeout, ServiceFailed, PathRefused):
        assert issubclass(kind, CellError)
    assert issubclass(PathRefused, ServiceFailed)


def test_a_service_belongs_to_the_node_of_its_namespace():
    assert node_of('/sim/reset') == 'sim'
    assert node_of('/policy_server/generate_path') == 'policy_server'
