"""The belt model: solver, contact geometry against PyBullet, tension law, pull test data."""

import csv
import dataclasses

import numpy as np
import pybullet
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from pybullet_utils.bullet_client import BulletClient

from belt_common.kinematics import Kinematics
from belt_description.task_board import load_task_board
from sim_bridge import belt_kernels
from sim_bridge.belt import BeltParameters, BoardSolids, ElasticBelt, resample_closed, seated_path
from sim_bridge.evaluation import seating, strand_contact
from sim_bridge.pull_experiment import CSV_HEADER, PullSchedule, run, write_bag, write_csv
from sim_bridge.truth import nominal_truth
from sim_bridge.world import SimWorld

BOARD = load_task_board()


def test_cyclic_tridiagonal_solve_matches_a_dense_solve():
    rng = np.random.default_rng(4)
    count = 80
    coupling = rng.uniform(-1.0, 1.0, count)
    diagonal = np.abs(coupling) + np.abs(np.roll(coupling, 1)) + rng.uniform(0.1, 2.0, count)
    matrix = np.diag(diagonal)
    for edge in range(count):
        matrix[edge, (edge + 1) % count] = matrix[(edge + 1) % count, edge] = coupling[edge]
    rhs = rng.normal(size=count)
    solution = belt_kernels.solve_cyclic(diagonal, coupling, rhs)
    assert np.allclose(solution, np.linalg.solve(matrix, rhs), atol=1e-12)


def test_board_solids_agree_with_pybullet_and_the_compiled_kernel():
    solids = BoardSolids(BOARD)
    client = BulletClient(connection_mode=pybullet.DIRECT)
    try:
        bodies = []
        for primitive in BOARD.collision_primitives():
            if primitive.shape != 'cylinder':
                continue
            radius, length = primitive.size
            shape = client.createCollisionShape(pybullet.GEOM_CYLINDER, radius=radius,
                                                height=length)
            bodies.append(client.createMultiBody(0.0, shape, -1,
                                                 list(primitive.base_T_primitive[:3, 3])))
        probe = client.createMultiBody(0.0, client.createCollisionShape(
            pybullet.GEOM_SPHERE, radius=1e-4), -1, [0.0, 0.0, 5.0])
        rng = np.random.default_rng(2)
        cylinders, plate = solids.kernel_arrays()
        distance, normal = np.empty(len(cylinders) + 1), np.empty((len(cylinders) + 1, 3))
        checked = 0
        for _ in range(200):
            pulley = BOARD.pulleys[rng.choice(list(BOARD.pulleys))]
            board_p = np.append(pulley.board_p_center[:2] + rng.uniform(-0.03, 0.03, 2),
                                rng.uniform(0.005, 0.05))
            numpy_distance, _ = solids.signed_distance(board_p[None])
            belt_kernels.solid_distances(board_p, cylinders, plate, distance, normal)
            assert min(distance) == pytest.approx(numpy_distance[0], abs=1e-12)
            if numpy_distance[0] <= 1e-3:
                continue  # PyBullet reports penetration depths only roughly
            base_p = BOARD.base_T_board[:3, :3] @ board_p + BOARD.base_T_board[:3, 3]
            client.resetBasePositionAndOrientation(probe, list(base_p), [0, 0, 0, 1])
            bullet = min(point[8] for body in bodies
                         for point in client.getClosestPoints(probe, body, 1.0))
            plate_distance = board_p[2] - solids.plate_top
            # Bullet keeps a collision margin of about 1 mm round convex shapes.
            assert min(bullet, plate_distance) == pytest.approx(numpy_distance[0], abs=1.5e-3)
            checked += 1
        assert checked > 100
    finally:
        client.disconnect()


def seated_belt(parameters: BeltParameters) -> ElasticBelt:
    nodes = resample_closed(seated_path(BOARD), parameters.nodes)
    base_nodes = nodes @ BOARD.base_T_board[:3, :3].T + BOARD.base_T_board[:3, 3]
    return ElasticBelt(parameters, BoardSolids(BOARD), base_nodes)


def test_seated_belt_tension_is_the_stiffness_times_the_stretch_and_stays_seated():
    truth = nominal_truth(BOARD)
    parameters = BeltParameters(truth.rest_length, truth.axial_stiffness, truth.damping,
                                truth.friction)
    belt = seated_belt(parameters)
    for _ in range(500):  # 1 s
        belt.step(0.002)
    predicted = truth.axial_stiffness * (BOARD.seated_path_length() / truth.rest_length - 1.0)
    # The 80-node polygon is 0.33 mm shorter than the pitch circles' path: 11 % less.
    assert belt.tension() == pytest.approx(predicted, rel=0.15)
    assert belt.tension() == pytest.approx(parameters.loop_stiffness * belt.elongation(),
                                           rel=0.02)
    assert np.std(belt.edge_force) < 0.25 * belt.tension()  # shared round the loop
    assert belt.max_speed() < 0.1  # node jitter of the 6-substep solve stays small
    assert seating(belt.board_positions(), BOARD)['seated']


def test_stiffer_belt_pulls_harder_in_proportion():
    tensions = []
    for stiffness in (480.0, 720.0):
        belt = seated_belt(BeltParameters(0.4, stiffness, 5000.0, 0.6))
        for _ in range(250):
            belt.step(0.002)
        tensions.append(belt.tension())
    assert tensions[1] / tensions[0] == pytest.approx(1.5, rel=0.05)


@pytest.fixture(scope='module')
def pull_rows():
    world = SimWorld()
    schedule = PullSchedule(rates=(0.002, 0.008, 0.032), amplitude=0.003, hold=0.2)
    rows = run(world, Kinematics(), schedule)
    yield rows, world.truth, schedule
    world.close()


def test_pull_experiment_csv_is_in_tension_at_several_rates(pull_rows, tmp_path):
    rows, truth, _ = pull_rows
    path = tmp_path / 'pull.csv'
    write_csv(path, rows)
    with open(path) as stream:
        reader = csv.reader(stream)
        assert tuple(next(reader)) == CSV_HEADER
        data = np.array([[float(value) for value in row] for row in reader])
    assert data.shape == rows.shape and np.allclose(data, rows, rtol=1e-8)
    time_s, elongation, rate, tension = data.T
    assert np.all(np.diff(time_s) > 0.0)
    assert np.mean(elongation > 0.0) > 0.95 and np.all(tension >= 0.0)
    assert tension.max() > 5.0
    # Three pull speeds: the elongation rate's plateaus are about 4x apart.
    speeds = np.abs(rate[np.abs(rate) > 5e-4])
    levels = [np.median(speeds[(speeds > low) & (speeds < high)])
              for low, high in ((5e-4, 0.008), (0.008, 0.03), (0.03, 0.2))]
    assert levels[1] / levels[0] == pytest.approx(4.0, rel=0.3)
    assert levels[2] / levels[1] == pytest.approx(4.0, rel=0.3)
    # The slope of tension over elongation is the true loop stiffness.
    slope = np.polyfit(elongation, tension, 1)[0]
    assert slope == pytest.approx(truth.axial_stiffness / truth.rest_length, rel=0.05)


def test_tension_rises_monotonically_with_elongation_when_pulled_slowly(pull_rows):
    rows, _, schedule = pull_rows
    hold = round(schedule.hold / 0.002)
    ramp = round(schedule.amplitude / schedule.rates[0] / 0.002)
    up = rows[hold:hold + ramp]  # the slowest pull, outward
    elongation, tension = up[:, 1], up[:, 3]
    edges = np.linspace(elongation.min(), elongation.max(), 11)
    means = [tension[(elongation >= low) & (elongation <= high)].mean()
             for low, high in zip(edges[:-1], edges[1:])]
    assert np.all(np.diff(means) > 0.0)
    assert means[-1] - means[0] > 3.0


def test_belt_stays_intact_through_repeated_stretching_and_release(pull_rows):
    world = SimWorld()
    schedule = PullSchedule(rates=(0.004, 0.016, 0.064, 0.016), amplitude=0.006, hold=0.1)
    run(world, Kinematics(), schedule)
    assert world.time > 3.0
    assert world.max_edge_stretch < 1e-3   # no gap between nodes beyond 1 mm
    assert world.max_belt_speed < 1.0      # and nothing flies off
    world.close()


def test_pull_experiment_bag_reads_back_with_the_mcap_library(pull_rows, tmp_path):
    rows, _, _ = pull_rows
    assert write_bag(tmp_path / 'bag', rows) == len(rows)
    mcap_files = list((tmp_path / 'bag').glob('*.mcap'))
    assert len(mcap_files) == 1 and (tmp_path / 'bag' / 'metadata.yaml').is_file()
    decoded = []
    with open(mcap_files[0], 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, message, ros in reader.iter_decoded_messages():
            assert channel.topic == '/sim/belt_state'
            decoded.append((message.log_time * 1e-9, ros.vector.x, ros.vector.y, ros.vector.z))
    assert np.allclose(np.array(decoded), rows, atol=1e-9)


def push_one_strand_across_the_other(parameters: BeltParameters,
                                     jump: float | None = None) -> tuple[ElasticBelt, float, list]:
    """Hold the seated belt's +y span at its middle and carry it 50 mm in -y in 1 s, through
    where the -y span runs, then hold it there 0.5 s (or jump the gripper by `jump` in one
    step): the belt, the closest the strands came (m), the faults of each step."""
    belt = seated_belt(parameters)
    board_p = belt.board_positions()
    held = int(np.argmin(np.linalg.norm(board_p - [-0.008, 0.024, 0.03], axis=1)))
    base_p_start = belt.positions[held].copy()
    assert belt.grasp(base_p_start, 0.001)
    across = BOARD.base_T_board[:3, :3] @ np.array([0.0, -1.0, 0.0])
    closest, faults = np.inf, []
    for step in range(1, 751 if jump is None else 2):
        carried = jump if jump is not None else 0.05 * min(step / 500, 1.0)
        belt.step(0.002, base_p_start + carried * across)
        closest = min(closest, belt.closest_strands()[0])
        faults.append(belt.fault())
    return belt, closest, faults


def test_strands_pushed_across_each_other_stay_a_belt_diameter_apart():
    truth = nominal_truth(BOARD)
    parameters = BeltParameters(truth.rest_length, truth.axial_stiffness, truth.damping,
                                truth.friction)
    belt, closest, faults = push_one_strand_across_the_other(parameters)
    assert closest >= parameters.diameter - 5e-5  # 4 mm, less 0.05 mm
    assert faults == [None] * 750
    # The carried strand did reach the other one: it pushed it along, stretching the belt.
    assert belt.tension() > 40.0
    # Without self-contact the same motion passes one strand through the other.
    _, through, _ = push_one_strand_across_the_other(
        dataclasses.replace(parameters, self_contact=False))
    assert through < 1e-4


def test_a_step_that_tears_the_belt_apart_is_a_fault_not_a_belt_state():
    truth = nominal_truth(BOARD)
    parameters = BeltParameters(truth.rest_length, truth.axial_stiffness, truth.damping,
                                truth.friction)
    # The gripper jumps 80 mm in one 2 ms step: no arm can, a solve must not pretend.
    _, _, faults = push_one_strand_across_the_other(parameters, jump=0.08)
    assert faults[0] is not None and faults[0].startswith('edge stretched')
    belt = seated_belt(parameters)
    belt.step(0.002)
    assert belt.fault() is None
    belt._velocities[3, 0] = np.nan  # what a blown-up solve leaves
    assert belt.fault() == 'non-finite state'


def test_the_evaluator_tells_a_belt_caught_on_itself():
    truth = nominal_truth(BOARD)
    parameters = BeltParameters(truth.rest_length, truth.axial_stiffness, truth.damping,
                                truth.friction)
    crossed, _, _ = push_one_strand_across_the_other(parameters)
    caught = strand_contact(crossed.closest_strands(), parameters.diameter)
    assert caught['caught_on_itself']
    assert caught['closest_strands_m'] == pytest.approx(parameters.diameter, abs=5e-5)
    seated = strand_contact(seated_belt(parameters).closest_strands(), parameters.diameter)
    assert not seated['caught_on_itself'] and seated['closest_strands_m'] > 0.009


def test_a_node_carried_through_a_flange_in_one_substep_stays_on_its_side():
    solids = BoardSolids(BOARD)
    cylinders, plate = solids.kernel_arrays()
    distance, normal = np.empty(len(cylinders) + 1), np.empty((len(cylinders) + 1, 3))
    small = BOARD.pulleys['small']
    flange = next(row for row in cylinders
                  if np.allclose(row[:2], small.board_p_center[:2]) and row[2] == pytest.approx(
                      0.5 * small.flange_diameter) and row[3] > small.groove_height)
    top, bottom = flange[4], flange[3]
    x, y = flange[0] + 0.015, flange[1]   # over the flange, 5 mm inside its rim
    start = np.array([x, y, top + 0.003])
    # Carried 8 mm down in one substep, through the 3 mm upper flange into the groove.
    point = np.array([x, y, bottom - 0.002])
    belt_kernels._stop_before_passing_through(start, point, cylinders, plate, distance,
                                              normal, 0.002)
    assert top <= point[2] <= start[2]
    # A centre already 2.5 mm into the flange from above leaves upwards, though the bottom
    # face is nearer.
    inside = np.array([x, y, top - 0.0025])
    gap = belt_kernels.exit_through_entry(start, inside, flange, normal[0])
    assert normal[0] == pytest.approx([0.0, 0.0, 1.0]) and gap == pytest.approx(-0.0025)
    # Under the plate (a belt hanging off its edge) the plate's top holds nothing up.
    below = np.array([0.1, 0.0, solids.plate_bottom - 0.001])
    belt_kernels.solid_distances(below, cylinders, plate, distance, normal)
    assert distance[-1] == 1e9 and np.isinf(solids.distances(below[None])[0][0, -1])
    on_top = np.array([0.1, 0.0, solids.plate_top + 0.001])
    belt_kernels.solid_distances(on_top, cylinders, plate, distance, normal)
    assert distance[-1] == pytest.approx(0.001)
