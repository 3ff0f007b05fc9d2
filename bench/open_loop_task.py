"""Open-loop check of the seating motion in the sim: nominal world, randomised truths,
robustness to the target pulley's offset and to the belt's spread, and corrections.

    source scripts/env.sh && python bench/open_loop_task.py --json out/open_loop_task.json \
        [--seeds 20] [--offsets 2 4 6 8] [--directions 8] [--no-sweeps]

Each run resets the world (`SimWorld`, deterministic), follows the task's seating motion
(config/task_board.yaml, task.seating_motion) planned on the nominal board open loop
(sim_bridge.seating), lets go, settles 0.6 s and asks the evaluator. Reported:
- `nominal`: the nominal world (success, peak tension, coverages).
- `seeds`: randomised truths (the sim node's default spreads), k of N successes.
- `offset_sweep`: nominal belt, target pulley moved by size (mm) in each direction
  (degrees, board frame; 0 = away from the large pulley); `corrected` reruns each failure
  with the motion planned on the moved pulley (the correction a person would make: shift
  the motion with the pulley).
- `belt_sweep`: centred pulley, belt stiffness and rest length at the spread's corners.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time
from pathlib import Path

import numpy as np
from bench_output import write_figures

from belt_common.kinematics import Kinematics
from sim_bridge.seating import MotionVariant, run_motion
from sim_bridge.truth import Randomisation, nominal_truth, sample_truth, true_board
from sim_bridge.world import SimWorld


def summary(run) -> dict:
    metrics = run.metrics
    return {'success': run.success, 'seated': metrics['seated'],
            'peak_tension_n': round(metrics['peak_tension_n'], 2),
            'small_coverage_rad': round(metrics['small_coverage_rad'], 3),
            'large_coverage_rad': round(metrics['large_coverage_rad'], 3),
            'max_height_off_groove_plane_mm': round(
                1e3 * metrics['max_height_off_groove_plane_m'], 2)}


def run_truth(world: SimWorld, kinematics: Kinematics, truth, plan_board=None,
              variant: MotionVariant | None = None) -> dict:
    world.reset(truth)
    variant = variant or MotionVariant()
    return summary(run_motion(world, kinematics, plan_board or world.nominal_board, variant))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--json', type=Path, required=True)
    parser.add_argument('--seeds', type=int, default=20)
    parser.add_argument('--offsets', type=float, nargs='*', default=[2.0, 4.0, 6.0, 8.0],
                        help='target pulley offsets to sweep (mm)')
    parser.add_argument('--directions', type=int, default=8)
    parser.add_argument('--no-sweeps', action='store_true')
    args = parser.parse_args()
    started = time.monotonic()
    world, kinematics = SimWorld(), Kinematics()
    nominal = nominal_truth(world.nominal_board)
    result: dict = {'nominal': run_truth(world, kinematics, nominal)}
    print('nominal', result['nominal'], flush=True)

    seeds = []
    for seed in range(args.seeds):
        truth = sample_truth(world.nominal_board, seed, Randomisation())
        seeds.append({'seed': seed, **truth.to_dict(), **run_truth(world, kinematics, truth)})
        print('seed', seed, seeds[-1]['success'], seeds[-1]['peak_tension_n'], flush=True)
    result['seeds'] = {'successes': sum(row['success'] for row in seeds), 'runs': len(seeds),
                       'rows': seeds}

    if not args.no_sweeps:
        sweep = []
        for size in args.offsets:
            for index in range(args.directions):
                angle = 360.0 * index / args.directions
                offset = 1e-3 * size * np.array([math.cos(math.radians(angle)),
                                                 math.sin(math.radians(angle))])
                truth = dataclasses.replace(nominal, target_offset=offset)
                board = true_board(world.nominal_board, truth)
                seated_stretch = board.seated_path_length() / truth.rest_length - 1.0
                row = {'offset_mm': size, 'direction_deg': angle,
                       'seated_stretch': round(seated_stretch, 5),
                       **run_truth(world, kinematics, truth)}
                if not row['success']:
                    # The correction: the same motion about where the pulley really is.
                    row['corrected'] = run_truth(world, kinematics, truth, plan_board=board)
                sweep.append(row)
                print('offset', size, angle, row['success'],
                      row.get('corrected', {}).get('success'), row['peak_tension_n'], flush=True)
        result['offset_sweep'] = sweep
        belt = []
        spread = Randomisation()
        for stiffness in (-1.0, 0.0, 1.0):
            for length in (-1.0, 0.0, 1.0):
                truth = dataclasses.replace(
                    nominal,
                    axial_stiffness=nominal.axial_stiffness
                    * (1 + stiffness * spread.stiffness_spread),
                    rest_length=nominal.rest_length * (1 + length * spread.rest_length_spread))
                belt.append({'stiffness_factor': 1 + stiffness * spread.stiffness_spread,
                             'rest_length_m': truth.rest_length,
                             **run_truth(world, kinematics, truth)})
                print('belt', belt[-1]['stiffness_factor'], truth.rest_length,
                      belt[-1]['success'], belt[-1]['peak_tension_n'], flush=True)
        result['belt_sweep'] = belt
    result['wall_time_s'] = round(time.monotonic() - started, 1)
    write_figures(args.json, result, shown={
        'nominal': result['nominal'],
        'seeds': f"{result['seeds']['successes']}/{result['seeds']['runs']}"})
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
