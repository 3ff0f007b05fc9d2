"""The simulated person: guides the tool along what they intend (the seating motion round the
real pulley, or the path shifted by its offset), within a force limit."""

import numpy as np
import pytest

from belt_description.task_board import load_task_board
from hybrid_controller.operator_model import (
    CorrectingIntention,
    OffsetIntention,
    OperatorSettings,
    SeatingIntention,
    SimulatedOperator,
)

DT = 0.002
GROOVE = np.array([0.765, 0.0, 0.03])
OFFSET = np.array([0.003, -0.004, 0.0])


def offset_operator(settings, offset=OFFSET, seed=0):
    return SimulatedOperator(settings, OffsetIntention(settings, GROOVE, offset), seed=seed)


def compliant_tool(operator, stiffness, seconds, height, belt_force=(0.0, 0.0, 0.0)):
    """A tool on an admittance (mass-damper-spring about the reference) pushed by the person."""
    mass, damping = 10.0, 300.0
    reference = GROOVE + [0.02, 0.0, height]
    offset, velocity = np.zeros(3), np.zeros(3)
    pushes, intended = [], None
    for k in range(int(seconds / DT)):
        push, intended = operator.force(k * DT, reference + offset, reference)
        velocity += (push + belt_force - damping * velocity - stiffness * offset) / mass * DT
        offset += velocity * DT
        pushes.append(push)
    return offset, intended, np.array(pushes)


@pytest.mark.parametrize('stiffness', [0.0, 500.0, 3000.0])
def test_the_tool_ends_where_the_person_intends_near_the_pulley(stiffness):
    operator = offset_operator(OperatorSettings(noise_std=0.0), seed=1)
    offset, intended, pushes = compliant_tool(operator, stiffness, 6.0, height=0.005)
    assert np.allclose(intended, OFFSET)
    assert np.linalg.norm(offset - OFFSET) < 3e-4
    assert np.linalg.norm(pushes, axis=1).max() <= 30.0 + 1e-9


def test_high_above_the_board_the_person_lets_the_robot_carry_the_belt():
    operator = offset_operator(OperatorSettings(noise_std=0.0))
    offset, intended, _ = compliant_tool(operator, 500.0, 2.0, height=0.10)
    assert np.allclose(intended, 0.0) and np.linalg.norm(offset) < 1e-6
    tool = GROOVE + [0.0, 0.0, 0.04]
    halfway = operator.intention.correction(0.0, tool, tool)
    assert np.allclose(halfway, 0.5 * OFFSET)


def test_a_strong_pull_is_met_with_at_most_the_force_limit():
    operator = offset_operator(OperatorSettings(noise_std=0.0, integral_limit=100.0),
                               np.array([0.05, 0.0, 0.0]))
    _, _, pushes = compliant_tool(operator, 3000.0, 3.0, height=0.0,
                                  belt_force=np.array([-40.0, 0.0, 0.0]))
    assert np.linalg.norm(pushes, axis=1).max() == pytest.approx(30.0, rel=1e-6)


def test_tremor_has_the_configured_size_and_the_reaction_is_delayed():
    operator = offset_operator(OperatorSettings(noise_std=0.5, stiffness=0.0,
                                                integral_gain=0.0, damping=0.0), seed=3)
    tool = GROOVE + [0.0, 0.0, 0.2]
    pushes = np.array([operator.force(k * DT, tool, tool)[0] for k in range(20000)])
    assert np.std(pushes[2000:], axis=0) == pytest.approx(np.full(3, 0.5), rel=0.25)
    delayed = offset_operator(OperatorSettings(noise_std=0.0, integral_gain=0.0, damping=0.0),
                              np.zeros(3))
    reference = GROOVE + [0.0, 0.0, 0.2]
    forces = [delayed.force(k * DT, reference + ([0.01, 0, 0] if k >= 50 else 0.0),
                            reference)[0][0] for k in range(200)]
    first = next(k for k, f in enumerate(forces) if abs(f) > 1e-9)
    assert (first - 50) * DT == pytest.approx(0.15, abs=2 * DT)


def test_the_seating_intention_leads_the_tool_round_the_real_pulley_at_the_reference_pace():
    """A tool on a 500 N/m admittance about a reference that stays at the start: the person
    pushes it along the seating path of a board whose pulley is 2 mm off, paced by progress."""
    board = load_task_board().with_target_offset(np.array([0.002, -0.001]))
    path = board.base_seating_path()
    intention = SeatingIntention(path, finish=1.0)
    assert np.allclose(intention.point(0.0), path[0]) and np.allclose(intention.point(1.0),
                                                                        path[-1])
    operator = SimulatedOperator(OperatorSettings(noise_std=0.0), intention)
    reference, offset, velocity = path[0], np.zeros(3), np.zeros(3)
    duration, lags, tool_path = 8.0, [], []
    for k in range(int(12.0 / DT)):
        progress = k * DT / duration
        push, intended = operator.force(k * DT, reference + offset, reference, progress)
        velocity += (push - 300.0 * velocity - 500.0 * offset) / 10.0 * DT
        offset += velocity * DT
        tool_path.append(reference + offset)
        if progress <= 1.0:
            lags.append(np.linalg.norm(reference + offset - intention.point(progress)))
        assert np.linalg.norm(push) <= 30.0 + 1e-9
    assert np.allclose(intended, path[-1] - reference)
    assert np.linalg.norm(reference + offset - path[-1]) < 5e-4  # ends at the real goal
    # Along the way the tool lags the pace by the reaction delay and the admittance (the
    # path runs at about 2 cm/s) and cuts the swings' turning points a little: it stays on
    # the path's geometry to about a millimetre (1.4 mm RMS measured).
    dense = np.array([intention.point(s) for s in np.linspace(0.0, 1.0, 4000)])
    off_path = [np.min(np.linalg.norm(dense - p, axis=1)) for p in tool_path[::10]]
    assert np.sqrt(np.mean(np.square(lags))) < 1e-2
    assert np.sqrt(np.mean(np.square(off_path))) < 2e-3


def correcting(settings=None):
    """What works: out to +y and back, then down; the other pulley 130 mm along -x."""
    settings = settings or OperatorSettings(noise_std=0.0)
    path = np.array([[0.80, 0.00, 0.07], [0.80, 0.02, 0.05], [0.80, 0.00, 0.04],
                     [0.80, 0.00, 0.03]])
    return CorrectingIntention(settings, path, np.array([0.67, 0.0, 0.03]),
                               np.array([0.0, 0.0, 1.0])), path


def test_the_correcting_person_wants_what_works_where_the_path_misses_it():
    intention, path = correcting()
    # A reference along what works, 2 mm off in x all the way: the correction is the 2 mm.
    shift = np.array([0.002, 0.0, 0.0])
    along = [path[0] + s * (path[1] - path[0]) for s in np.linspace(0, 1, 40)]
    along += [path[1] + s * (path[2] - path[1]) for s in np.linspace(0, 1, 40)]
    corrections = [intention.correction(0.0, p + shift, p + shift) for p in along]
    assert np.allclose(corrections, -shift, atol=3e-4)
    # Out and back through the same points: followed back, not short-cut to the end.
    assert intention.points[intention.index] == pytest.approx(path[2], abs=1e-3)


def test_the_correcting_person_eases_off_as_the_belt_pulls():
    intention, path = correcting()
    tool = path[0]
    assert np.allclose(intention.ease(tool, tension=20.0), 0.0)  # below ease_from (28 N)
    ease = intention.ease(tool, tension=38.0)                      # 10 N above it
    assert np.linalg.norm(ease) == pytest.approx(10.0 * 3e-4)
    assert ease[0] < 0.0 and abs(ease[2]) < 1e-12  # towards the other pulley, in the plane
