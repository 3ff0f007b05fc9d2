"""The evaluator discriminates: the task's seating motion run open loop in the world seats
the belt (success); the same motion stopped short, shifted off the groove, or letting go
early does not."""

import numpy as np
import pytest

from belt_common.kinematics import Kinematics
from sim_bridge.belt import MAX_EDGE_STRETCH, MAX_NODE_SPEED
from sim_bridge.evaluation import WRAP_MARGIN
from sim_bridge.robustness import KINDS, displaced, perturbed_run
from sim_bridge.seating import MotionVariant, path_with_variant, run_motion
from sim_bridge.world import SimWorld


@pytest.fixture(scope='module')
def cell():
    world = SimWorld()
    yield world, Kinematics()
    world.close()


def run(cell, variant=None):
    world, kinematics = cell
    variant = variant or MotionVariant()
    world.reset()
    return run_motion(world, kinematics, world.nominal_board, variant)


def test_the_seating_motion_seats_the_belt_within_the_tension_limit(cell):
    result = run(cell)
    metrics = result.metrics
    assert result.success and metrics['seated'] and metrics['released']
    assert metrics['small_coverage_rad'] >= metrics['small_wrap_rad'] - WRAP_MARGIN
    assert metrics['large_coverage_rad'] >= metrics['large_wrap_rad'] - WRAP_MARGIN
    assert metrics['max_height_off_groove_plane_m'] < 1e-3
    # Measured 23.9 N peak (the +y strand hooked, the -y strand dragged off the flange):
    # within 60 % of the 40 N limit; seated and let go, the belt keeps the seated
    # stretch's ~4 N.
    assert 15.0 < metrics['peak_tension_n'] <= 24.0
    assert 2.0 < metrics['tension_n'] < 7.0
    assert max(result.via_tension_n) < 32.0


def test_stopping_short_leaves_the_second_strand_on_the_flange(cell):
    result = run(cell, MotionVariant(stop_fraction=0.6))
    metrics = result.metrics
    assert not result.success and not metrics['seated']
    assert metrics['small_coverage_rad'] < 1.5   # measured 0.65 rad: one flank only
    assert metrics['loops_other']


def test_missing_the_groove_by_6_mm_is_a_failure(cell):
    # Toward -y: 6 mm toward +y the motion still seats the belt (over the limit, 41.7 N).
    result = run(cell, MotionVariant(board_shift=(0.0, -0.006, 0.0)))
    metrics = result.metrics
    assert not result.success and not metrics['seated_target']
    assert metrics['small_nodes_in_groove'] == 0


def test_letting_go_early_drops_the_belt(cell):
    result = run(cell, MotionVariant(release_fraction=0.3))
    metrics = result.metrics
    assert not result.success and metrics['released']
    assert metrics['small_nodes_in_groove'] == 0 and not metrics['loops_other']


def test_variants_change_the_path_as_asked(cell):
    world, _ = cell
    path = world.nominal_board.board_seating_path()
    short = path_with_variant(path, MotionVariant(stop_fraction=0.5))
    lengths = [float(((p[1:] - p[:-1]) ** 2).sum(axis=1).__pow__(0.5).sum()) for p in (path, short)]
    assert lengths[1] == pytest.approx(0.5 * lengths[0], rel=1e-9)
    shifted = path_with_variant(path, MotionVariant(board_shift=(0.0, 0.006, 0.0)))
    assert shifted[0] == pytest.approx(path[0])
    assert shifted[1:, 1] - path[1:, 1] == pytest.approx([0.006] * (len(path) - 1))
    with pytest.raises(ValueError, match='stop_fraction'):
        MotionVariant(stop_fraction=1.5)


def test_perturbed_runs_of_every_kind_keep_the_solve_sound(cell):
    world, kinematics = cell
    runs = [perturbed_run(world, kinematics, index) for index in range(6)]
    assert [run.kind for run in runs] == list(KINDS) * 2
    assert [run.fault for run in runs] == [None] * 6
    # Room left below the bounds: 4.3 mm and 12.6 m/s at most in these six (a release
    # under tension).
    assert max(run.max_edge_stretch_m for run in runs) < 0.5 * MAX_EDGE_STRETCH
    assert max(run.max_belt_speed_mps for run in runs) < 0.5 * MAX_NODE_SPEED
    displaced_board = displaced(world.nominal_board, np.random.default_rng(0), amount=0.0015)
    for nominal, moved in zip(world.nominal_board.seating_motion.via,
                              displaced_board.seating_motion.via):
        assert abs(moved.radius - nominal.radius) <= 0.0015
        assert abs(moved.angle - nominal.angle) * nominal.radius <= 0.0015 + 1e-12
        assert -0.00075 <= moved.height - nominal.height <= 0.0015
