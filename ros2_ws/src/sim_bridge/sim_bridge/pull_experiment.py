"""Console script `pull_experiment`: the belt identification experiment in the simulated cell.

The belt is looped in the start pulley's groove and held by the gripper in the groove plane,
on the centre line on the side away from the other pulley, where it is just taut. The arm
then pulls the gripper straight outward by `amplitude` and back, once per rate, holding
still in between, while every physics step records the belt's elongation (centre-line
length minus the true rest length), its rate and its tension. The CSV (header
`time_s,elongation_m,elongation_rate_mps,tension_n`) is what belt_planner's
Levenberg-Marquardt identification of F = k d^beta + lambda d^beta d_dot reads; `--bag`
also writes the samples as /sim/belt_state (geometry_msgs/Vector3Stamped) to a rosbag2 bag.

It drives the world module directly rather than the running graph: the experiment is then
deterministic for a seed and runs as fast as the machine allows.

    pull_experiment --output pull.csv [--seed 3] [--rates 1 4 16] [--amplitude 4] [--bag DIR]
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from belt_common.kinematics import IkOptions, Kinematics
from belt_description.task_board import TaskBoard, load_task_board
from sim_bridge.truth import Randomisation, nominal_truth, sample_truth
from sim_bridge.world import SimWorld

CSV_HEADER = ('time_s', 'elongation_m', 'elongation_rate_mps', 'tension_n')
BELT_STATE_TOPIC = '/sim/belt_state'


@dataclass(frozen=True)
class PullSchedule:
    rates: tuple[float, ...] = (0.001, 0.004, 0.016)  # m/s of the gripper
    amplitude: float = 0.004                           # m outward from the just-taut point
    hold: float = 0.3                                  # s still before each pull and at the end
    preload: float = 0.0005                            # m beyond just taut where pulls start

    def __post_init__(self) -> None:
        if not self.rates or any(not (0.0 < rate <= 0.1) for rate in self.rates):
            raise ValueError(f'pull rates must be in (0, 0.1] m/s, got {self.rates}')
        if not 0.0 < self.amplitude <= 0.01:
            raise ValueError(f'pull amplitude must be in (0, 0.01] m, got {self.amplitude}')
        if self.hold < 0.0 or self.preload < 0.0:
            raise ValueError('hold and preload must not be negative')

    def offsets(self, timestep: float) -> np.ndarray:
        """Gripper displacement outward (m) at every physics step of the experiment."""
        pieces = []
        for rate in self.rates:
            pieces.append(np.full(round(self.hold / timestep), self.preload))
            steps = max(2, round(self.amplitude / rate / timestep))
            ramp = self.preload + np.linspace(0.0, self.amplitude, steps)
            pieces += [ramp, ramp[::-1]]
        pieces.append(np.full(round(self.hold / timestep), self.preload))
        return np.concatenate(pieces)


def pull_direction(board: TaskBoard) -> np.ndarray:
    """Unit vector in the board plane from the other pulley through the start pulley."""
    away = board.start_pulley.board_p_center[:2] - board.target_pulley.board_p_center[:2]
    return np.append(away / np.linalg.norm(away), 0.0)


def taut_distance(board: TaskBoard, rest_length: float) -> float:
    """Gripper distance from the start pulley's axis, in its groove plane, at which the belt
    wrapped round it and running straight to the gripper is exactly `rest_length` long."""
    radius = board.start_pulley.pitch_radius

    def length(distance: float) -> float:
        return (2.0 * math.sqrt(distance ** 2 - radius ** 2)
                + radius * (2.0 * math.pi - 2.0 * math.acos(radius / distance)))

    low, high = radius * 1.001, 1.0
    for _ in range(80):
        middle = 0.5 * (low + high)
        low, high = (middle, high) if length(middle) < rest_length else (low, middle)
    return 0.5 * (low + high)


def run(world: SimWorld, kinematics: Kinematics, schedule: PullSchedule) -> np.ndarray:
    """Run the pull on `world` (its truth already set); returns rows of CSV_HEADER."""
    board = world.board
    direction = pull_direction(board)
    pulley = board.start_pulley
    center = np.append(pulley.board_p_center[:2], pulley.groove_height)
    just_taut = center + taut_distance(board, world.truth.rest_length) * direction

    def base_point(offset: float) -> np.ndarray:
        board_p = just_taut + offset * direction
        return board.base_T_board[:3, :3] @ board_p + board.base_T_board[:3, 3]

    # Joint poses along the pull line every 0.25 mm, tool z down as at home.
    pose = kinematics.frame_pose(kinematics.config.home)
    offsets = schedule.offsets(world.timestep)
    knots = np.arange(0.0, offsets.max() + 2.5e-4, 2.5e-4)
    q, knot_q = kinematics.config.home.copy(), []
    for offset in knots:
        pose[:3, 3] = base_point(offset)
        result = kinematics.solve_ik(pose, q, options=IkOptions(restarts=2))
        if not result.success:
            raise RuntimeError(f'pull line out of reach: {result.message}')
        q = result.q
        knot_q.append(q)
    knot_q = np.array(knot_q)

    def joints_at(offset: float) -> np.ndarray:
        return np.array([np.interp(offset, knots, knot_q[:, joint])
                         for joint in range(knot_q.shape[1])])

    world.reset(world.truth, q=joints_at(offsets[0]), belt_shape='start',
                board_p_grasp=just_taut + offsets[0] * direction)
    rows = np.empty((len(offsets), len(CSV_HEADER)))
    for index, offset in enumerate(offsets):
        world.command(joints_at(offset))
        world.step()
        rows[index] = (world.time, world.belt.elongation(), world.elongation_rate,
                       world.belt.tension())
    return rows


def write_csv(path: Path, rows: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, 'w', newline='') as stream:
        writer = csv.writer(stream)
        writer.writerow(CSV_HEADER)
        writer.writerows([f'{value:.9g}' for value in row] for row in rows)


def write_bag(path: Path, rows: np.ndarray) -> int:
    """The samples as /sim/belt_state (x elongation, y rate, z tension) in a rosbag2 bag."""
    from geometry_msgs.msg import Vector3Stamped
    from rclpy.serialization import serialize_message

    from belt_common.bags import BagWriter

    message = Vector3Stamped()
    with BagWriter(path, custom_metadata={'experiment': 'belt pull test'}) as bag:
        bag.add_topic(BELT_STATE_TOPIC, 'geometry_msgs/msg/Vector3Stamped')
        for t, elongation, rate, tension in rows:
            t_ns = int(round(t * 1e9))
            message.header.stamp.sec, message.header.stamp.nanosec = divmod(t_ns, 10 ** 9)
            message.vector.x, message.vector.y, message.vector.z = elongation, rate, tension
            bag.write(BELT_STATE_TOPIC, t_ns, serialize_message(message))
    return len(rows)


@dataclass(frozen=True)
class PullExperimentResult:
    samples: int
    samples_in_tension: int
    simulated_s: float
    wall_s: float
    max_elongation_m: float
    max_tension_n: float
    true_loop_stiffness_n_per_m: float   # the truth's, for comparing with the identified one


def pull_experiment(seed: int, output: Path, bag: Path | None = None,
                    schedule: PullSchedule | None = None) -> PullExperimentResult:
    """Run the pull test on the belt of truth `seed` (-1: nominal) in a world of its own;
    the samples go to the CSV `output` (and the bag `bag`). ValueError, RuntimeError or
    OSError saying why it could not."""
    schedule = schedule or PullSchedule()
    board = load_task_board()
    truth = nominal_truth(board) if seed < 0 else sample_truth(board, seed, Randomisation())
    world = SimWorld(board=board, truth=truth)
    try:
        began = time.monotonic()
        rows = run(world, Kinematics(), schedule)
        elapsed = time.monotonic() - began
    finally:
        world.close()
    write_csv(output, rows)
    if bag is not None:
        write_bag(bag, rows)
    return PullExperimentResult(samples=len(rows), samples_in_tension=int(np.sum(rows[:, 1] > 0.0)),
                          simulated_s=float(rows[-1, 0]), wall_s=elapsed,
                          max_elongation_m=float(rows[:, 1].max()),
                          max_tension_n=float(rows[:, 3].max()),
                          true_loop_stiffness_n_per_m=truth.axial_stiffness / truth.rest_length)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--output', type=Path, required=True, help='CSV file to write')
    parser.add_argument('--bag', type=Path, help='also write /sim/belt_state to this bag')
    parser.add_argument('--seed', type=int, default=-1,
                        help='truth seed (default -1: the nominal belt)')
    parser.add_argument('--rates', type=float, nargs='+', default=[1.0, 4.0, 16.0],
                        help='gripper pull speeds (mm/s)')
    parser.add_argument('--amplitude', type=float, default=4.0, help='pull distance (mm)')
    parser.add_argument('--hold', type=float, default=0.3, help='still time between pulls (s)')
    args = parser.parse_args(argv)
    try:
        schedule = PullSchedule(tuple(rate * 1e-3 for rate in args.rates),
                                args.amplitude * 1e-3, args.hold)
        result = pull_experiment(args.seed, args.output, args.bag, schedule)
    except (ValueError, RuntimeError, OSError) as error:
        print(f'[pull_experiment] failed: {error}', file=sys.stderr)
        return 1
    print(f'[pull_experiment] {result.samples} samples, {result.simulated_s:.2f} s simulated in '
          f'{result.wall_s:.2f} s; elongation up to {result.max_elongation_m * 1e3:.2f} mm, '
          f'tension up to {result.max_tension_n:.2f} N ({result.samples_in_tension} samples in '
          f'tension); true loop stiffness {result.true_loop_stiffness_n_per_m:.0f} N/m; wrote '
          f'{args.output}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
