"""A timed joint path run open loop in the cell, and the strands' states at the pulley."""

import numpy as np
import pytest

from belt_common.kinematics import Kinematics
from belt_description.task_board import load_task_board
from sim_bridge.belt import seated_path
from sim_bridge.open_loop import run_joint_path, scripted_joint_path, strand_states
from sim_bridge.seating import run_motion
from sim_bridge.world import SimWorld


def test_a_seated_belt_has_both_strands_in_the_groove_and_a_lifted_one_not():
    board = load_task_board()
    nodes = seated_path(board)
    states = strand_states(nodes, board)
    assert {s['state'] for s in states.values()} == {'in_groove'}
    assert all(s['seated_nodes'] >= 10 for s in states.values())
    # The + strand (board +y of the centre line) lifted 6 mm: on the flange, the other in.
    lifted = nodes.copy()
    plus = lifted[:, 1] > board.target_pulley.board_p_center[1]
    lifted[plus, 2] += 0.006
    states = strand_states(lifted, board)
    assert states['+']['state'] == 'above_groove' and states['+']['height_mm'] == \
        pytest.approx(6.0, abs=0.01)
    assert states['-']['state'] == 'in_groove'
    # Both pulled out into the plate plane 5 mm below the groove: below it.
    lowered = nodes.copy()
    lowered[:, 2] -= 0.005
    assert {s['state'] for s in strand_states(lowered, board).values()} == {'below_groove'}


def test_the_scripted_motion_as_a_joint_path_seats_the_belt_as_it_does_directly():
    world, kinematics = SimWorld(), Kinematics()
    try:
        path, marks = scripted_joint_path(world, kinematics)
        assert len(marks) == len(world.nominal_board.seating_motion.via) - 1
        assert np.all(np.diff(marks) > 0.0) and marks[-1] < path.duration
        run = run_joint_path(world, path, marks)
        world.reset()
        direct = run_motion(world, kinematics, world.nominal_board)
    finally:
        world.close()
    assert run.success and direct.success
    assert run.metrics['peak_tension_n'] == pytest.approx(direct.metrics['peak_tension_n'],
                                                          rel=0.02)
    assert len(run.mark_strands) == len(marks) == len(run.mark_tension_n)
    assert {s['state'] for s in run.final_strands.values()} == {'in_groove'}
    # Before the swings neither strand is in the groove (both over the flange).
    assert {s['state'] for s in run.mark_strands[0].values()} == {'above_groove'}
