"""The PyBullet world: geometry as the planner's, servos, wrist sensor, truth, determinism,
evaluation."""

import numpy as np
import pinocchio as pin
import pytest

from belt_common.collision import build_collision_model
from belt_common.kinematics import Kinematics
from belt_description.task_board import load_task_board
from sim_bridge.truth import Randomisation, nominal_truth, sample_truth, true_board
from sim_bridge.world import SimWorld


@pytest.fixture(scope='module')
def world():
    world = SimWorld(with_belt=False)
    yield world
    world.close()


def test_board_has_plate_and_four_parts_per_pulley(world):
    assert len(world.board_bodies) == 1 + 4 * len(world.board.pulleys)
    assert {'plate', 'small_pulley_groove', 'large_pulley_upper_flange'} <= set(world.board_bodies)


def test_distances_agree_between_coal_and_pybullet(world):
    kinematics = Kinematics()
    model = build_collision_model(kinematics, world.board)
    data = model.createData()
    pairs = [(model.geometryObjects[p.first].name, model.geometryObjects[p.second].name)
             for p in model.collisionPairs]
    rng = np.random.default_rng(11)
    checked = 0
    for _ in range(5):
        q = kinematics.config.home + rng.uniform(-0.3, 0.3, size=6)
        pin.computeDistances(kinematics.model, kinematics.data, model, data, q)
        world.set_arm(q)
        for link, part in [('gripper_link', 'plate'), ('gripper_link', 'small_pulley_groove'),
                           ('wrist_3_link', 'large_pulley_upper_flange')]:
            coal_distance = data.distanceResults[pairs.index((f'{link}_0', part))].min_distance
            points = world.client.getClosestPoints(world.robot_id, world.board_bodies[part], 2.0,
                                                   linkIndexA=world.link_indices[link])
            bullet_distance = min(point[8] for point in points)
            # Bullet keeps a collision margin of about 1 mm around convex shapes.
            assert bullet_distance == pytest.approx(coal_distance, abs=2.5e-3)
            checked += 1
    assert checked == 15


def test_servo_holds_still_and_tracks_a_ramp_within_velocity_limits(world):
    home = world.robot_config.home
    world.set_arm(home)
    for _ in range(500):
        world.step()
    assert np.max(np.abs(world.joints().position - home)) < 1e-4  # 1 s of gravity

    # Toward the arm pointing straight up, clear of the board, so no contact disturbs it.
    upright = np.array([0.0, -np.pi / 2, 0.0, -np.pi / 2, 0.0, 0.0])
    rate = 0.5 * np.sign(upright - home)  # rad/s on every joint, below all limits
    lag = []
    for step in range(1, 501):
        target = home + rate * step * world.timestep
        world.command(target)
        world.step()
        lag.append(np.max(np.abs(world.joints().position - target)))
    assert max(lag[50:]) < 2e-3  # rate x servo time constant (0.004 s) = 2 mrad

    world.command(upright)
    peak = 0.0
    for _ in range(100):
        world.step()
        assert not world.client.getContactPoints(bodyA=world.robot_id)
        peak = max(peak, np.max(np.abs(world.joints().velocity)
                                / world.robot_config.urdf_limits.velocity))
    assert peak <= 1.001  # the velocity motor overshoots its target by < 0.1 %


def test_rejects_a_timestep_outside_the_supported_range():
    with pytest.raises(ValueError, match='timestep'):
        SimWorld(timestep=0.5)


# --- wrist sensor, operator wrench, truth, determinism, evaluation (belt world) ---------


GRIPPER_MASS = 0.5  # kg, urdf gripper_link


def mean_wrench(world, steps):
    readings = []
    for _ in range(steps):
        world.step()
        readings.append(world.wrench())
    return np.mean(readings, axis=0)


def test_wrist_sensor_reads_the_hanging_gripper_within_noise(world):
    world.set_arm(world.robot_config.home)
    world.set_external_wrench(np.zeros(3), np.zeros(3))
    for _ in range(100):
        world.step()
    reading = mean_wrench(world, 500)
    tool_R_base = world.tool_pose()[:3, :3].T
    expected = tool_R_base @ np.array([0.0, 0.0, -9.81 * GRIPPER_MASS])
    # 2 N noise averaged over 500 samples: 0.09 N standard error.
    assert np.allclose(reading[:3], expected, atol=0.35)
    assert np.allclose(reading[3:], 0.0, atol=0.03)  # its weight acts along tool z


def test_a_push_deflects_the_stiff_arm_measurably_and_reads_on_the_sensor(world):
    world.set_arm(world.robot_config.home)
    for _ in range(100):
        world.step()
    rest = world.tool_pose()[:3, 3]
    before = mean_wrench(world, 250)
    push = np.array([10.0, 0.0, 0.0])
    world.set_external_wrench(push, np.zeros(3))
    for _ in range(250):
        world.step()
    deflection = world.tool_pose()[:3, 3] - rest
    during = mean_wrench(world, 250)
    world.set_external_wrench(np.zeros(3), np.zeros(3))
    for _ in range(500):
        world.step()
    back = world.tool_pose()[:3, 3] - rest
    assert 2e-5 < deflection[0] < 2e-3          # along the push: measurable, not limp
    assert np.linalg.norm(back) < 5e-6          # and the servos bring it back
    tool_R_base = world.tool_pose()[:3, :3].T
    assert np.allclose(during[:3] - before[:3], tool_R_base @ push, atol=0.4)


def test_truth_is_drawn_deterministically_within_its_spreads():
    board = load_task_board()
    spreads = Randomisation()
    first, again, other = (sample_truth(board, seed, spreads) for seed in (5, 5, 6))
    assert first.to_dict() == again.to_dict() and first.to_dict() != other.to_dict()
    for seed in range(40):
        truth = sample_truth(board, seed, spreads)
        assert np.linalg.norm(truth.target_offset) <= spreads.target_offset_radius
        assert abs(truth.rest_length / 0.4 - 1.0) <= spreads.rest_length_spread
        assert abs(truth.axial_stiffness / 600.0 - 1.0) <= spreads.stiffness_spread
        moved = true_board(board, truth)
        assert moved.seated_path_length() / truth.rest_length - 1.0 >= 0.002
        assert np.array_equal(moved.pulleys[board.looped_on].board_p_center,
                              board.pulleys[board.looped_on].board_p_center)
    assert nominal_truth(board).seed is None


def test_a_systematic_target_offset_shifts_every_draw_by_the_same_amount():
    board = load_task_board()
    biased = Randomisation(target_offset_radius=0.001, target_offset_bias_x=0.003,
                           target_offset_bias_y=-0.001)
    for seed in range(20):
        offset = sample_truth(board, seed, biased).target_offset
        assert np.linalg.norm(offset - np.array([0.003, -0.001])) <= 0.001 + 1e-12
    with pytest.raises(ValueError, match='within'):
        Randomisation(target_offset_bias_x=0.02)


@pytest.fixture(scope='module')
def belt_world():
    world = SimWorld()
    yield world
    world.close()


def run_commands(world, truth, steps=300):
    world.reset(truth)
    home = world.robot_config.home
    joints, nodes = [], []
    for step in range(steps):
        world.command(home + 0.03 * np.sin(step * 0.02 + np.arange(6)))
        world.step()
        joints.append(world.joints().position)
        nodes.append(world.belt.positions.copy())
    return np.array(joints), np.array(nodes), world.wrench()


def test_reset_rebuilds_the_same_world_for_the_same_seed(belt_world):
    truth = sample_truth(belt_world.nominal_board, 11)
    first = run_commands(belt_world, truth)
    second = run_commands(belt_world, truth)
    for a, b in zip(first, second):
        assert np.array_equal(a, b)  # bitwise: joints, belt nodes and sensor noise
    different = run_commands(belt_world, sample_truth(belt_world.nominal_board, 12))
    assert not np.array_equal(first[1], different[1])


def test_evaluation_tells_a_seated_belt_from_the_start_and_a_dropped_belt(belt_world):
    belt_world.reset(nominal_truth(belt_world.nominal_board), belt_shape='seated')
    for _ in range(250):
        belt_world.step()
    seated = belt_world.evaluate(40.0)
    assert seated['success'] and seated['seated'] and seated['released']
    assert seated['small_coverage_rad'] > seated['small_wrap_rad'] - 0.4
    assert seated['peak_tension_n'] < 10.0

    belt_world.reset(nominal_truth(belt_world.nominal_board))
    start = belt_world.evaluate(40.0)
    assert not start['success'] and not start['seated_target']
    assert start['large_nodes_in_groove'] > 10  # hooked round the large pulley

    belt_world.release()  # let go at the grasp point: the belt drops off the pulley
    for _ in range(1000):
        belt_world.step()
    dropped = belt_world.evaluate(40.0)
    assert not dropped['success'] and not dropped['seated']

    belt_world.reset(nominal_truth(belt_world.nominal_board), belt_shape='seated')
    strict = belt_world.evaluate(1.0)  # a limit below the seated tension itself
    belt_world.step()
    assert not belt_world.evaluate(1.0)['success'] or strict['peak_tension_n'] < 1.0


def test_a_simulation_fault_stops_the_belt_and_is_the_episodes_verdict(belt_world):
    belt_world.reset(nominal_truth(belt_world.nominal_board), belt_shape='seated')
    for _ in range(10):
        belt_world.step()
    assert belt_world.fault is None and 'simulation_fault' not in belt_world.evaluate(40.0)
    belt_world.belt._velocities[5, 2] = np.inf  # what a solve that blew up leaves behind
    belt_world.step()
    assert belt_world.fault == 'non-finite state at 0.022 s'
    for _ in range(50):  # the arm goes on; the belt stays stopped and pulls on nothing
        belt_world.step()
    assert np.all(np.isfinite(belt_world.joints().position))
    metrics = belt_world.evaluate(40.0)
    assert not metrics['success'] and metrics['simulation_fault'] == belt_world.fault
    assert metrics['reason'] == 'simulation fault: non-finite state at 0.022 s'
    belt_world.reset(nominal_truth(belt_world.nominal_board), belt_shape='seated')
    assert belt_world.fault is None
