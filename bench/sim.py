"""Benchmark the simulated cell in fast mode: arm + belt against the arm alone, same run.

    source scripts/env.sh && python bench/sim.py --json out/bench_sim.json [--seconds 60]

The arm stretches and releases the belt for `--seconds` of simulated time (the pull test's
motion, repeated at four speeds), stepping the world module as fast as it goes at the
default 500 Hz. The in-run baseline is the same command sequence on the arm without the
belt. Reports the real-time factor of both, the belt's widest gap between nodes (its
largest edge stretch) and fastest node over the run, and whether two runs of the same
seed give bitwise identical joint and belt trajectories.

Then the seating motion's robustness (`sim_bridge.robustness`): `--perturbed` runs of it,
open loop, displaced, let go early or swung across on randomised truths, counting the
simulation faults; its peak tension on the nominal world; and its successes on `--truths`
randomised truths (seeds 500 on: tuning seeds, never the held-out ones).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from bench_output import write_figures

from belt_common.kinematics import Kinematics
from sim_bridge.pull_experiment import PullSchedule, run
from sim_bridge.robustness import KINDS, perturbed_run
from sim_bridge.seating import run_motion
from sim_bridge.truth import nominal_truth, sample_truth
from sim_bridge.world import SimWorld

SCHEDULE = PullSchedule(rates=(0.004, 0.016, 0.064, 0.016), amplitude=0.006, hold=0.2)


def timed_run(with_belt: bool, seconds: float, seed: int) -> dict:
    world = SimWorld(with_belt=with_belt)
    world.truth = sample_truth(world.nominal_board, seed)
    kinematics = Kinematics()
    simulated, steps, max_gap, max_speed = 0.0, 0, 0.0, 0.0
    if not with_belt:
        _pull_joint_targets(world, kinematics)  # recorded (with a belt) before the clock starts
    began = time.perf_counter()
    while simulated < seconds:
        if with_belt:
            run(world, kinematics, SCHEDULE)
            max_gap = max(max_gap, world.max_edge_stretch)
            max_speed = max(max_speed, world.max_belt_speed)
        else:
            # The same joint motion without the belt: replay the pull's joint targets.
            world.reset(world.truth)
            for q in _pull_joint_targets(world, kinematics):
                world.command(q)
                world.step()
        simulated += world.time
        steps += world.steps
    elapsed = time.perf_counter() - began
    world.close()
    return {'simulated_s': simulated, 'wall_s': elapsed, 'steps': steps,
            'real_time_factor': simulated / elapsed, 'max_gap_m': max_gap,
            'max_belt_speed_mps': max_speed}


_TARGETS: list[np.ndarray] = []


def _pull_joint_targets(world: SimWorld, kinematics: Kinematics) -> list[np.ndarray]:
    """The joint targets the belt run commands, recorded once from a belt world."""
    if not _TARGETS:
        recorder = SimWorld()
        recorder.truth = world.truth
        commanded = []
        original = recorder.command

        def record(q):
            commanded.append(np.array(q))
            original(q)

        recorder.command = record
        run(recorder, kinematics, SCHEDULE)
        recorder.close()
        _TARGETS.extend(commanded)
    return _TARGETS


def deterministic(seed: int) -> bool:
    trajectories = []
    for _ in range(2):
        world = SimWorld()
        world.truth = sample_truth(world.nominal_board, seed)
        run(world, Kinematics(), PullSchedule(rates=(0.016,), amplitude=0.004, hold=0.1))
        trajectories.append((world.joints().position, world.belt.positions.copy(),
                             world.belt.edge_force.copy()))
        world.close()
    return all(np.array_equal(a, b) for a, b in zip(*trajectories))


def robustness(runs: int, truths: int) -> dict:
    """The seating motion's figures: perturbed runs and their faults, the nominal peak
    tension, the successes on randomised truths."""
    world, kinematics = SimWorld(), Kinematics()
    results = []
    for index in range(runs):
        results.append(perturbed_run(world, kinematics, index))
        if (index + 1) % 20 == 0:
            print(f'[sim bench] perturbed runs: {index + 1}/{runs}, faults so far '
                  f'{sum(r.fault is not None for r in results)}', flush=True)
    world.reset(nominal_truth(world.nominal_board))
    nominal = run_motion(world, kinematics, world.nominal_board)
    successes, peaks = 0, []
    for seed in range(500, 500 + truths):
        world.reset(sample_truth(world.nominal_board, seed))
        run = run_motion(world, kinematics, world.nominal_board)
        successes += run.success
        peaks.append(float(run.metrics['peak_tension_n']))
    world.close()
    faults = [f'run {r.index} ({r.kind}): {r.fault}' for r in results if r.fault is not None]
    return {
        'perturbed_runs': runs,
        'simulation_faults': len(faults),
        'faults': faults,
        'perturbed_by_kind': {kind: {
            'runs': sum(r.kind == kind for r in results),
            'seated': sum(r.kind == kind and r.success for r in results),
            'caught_on_itself': sum(r.kind == kind and r.caught_on_itself for r in results)}
            for kind in KINDS},
        'perturbed_peak_tension_n_max': max(r.peak_tension_n for r in results),
        'perturbed_edge_stretch_mm_max': 1e3 * max(r.max_edge_stretch_m for r in results),
        'perturbed_node_speed_mps_max': max(r.max_belt_speed_mps for r in results),
        'nominal_seated': nominal.success,
        'nominal_peak_tension_n': float(nominal.metrics['peak_tension_n']),
        'random_truths': truths,
        'random_truth_successes': successes,
        'random_truth_peak_tension_n_max': max(peaks),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--json', type=Path, required=True)
    parser.add_argument('--seconds', type=float, default=60.0)
    parser.add_argument('--seed', type=int, default=1)
    parser.add_argument('--perturbed', type=int, default=201,
                        help='perturbed seating runs (default 201: 67 of each kind; 0 with '
                        '--truths 0: the real-time factors only)')
    parser.add_argument('--truths', type=int, default=20)
    args = parser.parse_args()
    baseline = timed_run(False, args.seconds, args.seed)
    belt = timed_run(True, args.seconds, args.seed)
    result = {
        'real_time_factor': belt['real_time_factor'],
        'rtf_without_belt': baseline['real_time_factor'],
        'belt_max_gap_mm': belt['max_gap_m'] * 1e3,
        'deterministic': deterministic(args.seed),
        'belt_cost_ratio': baseline['real_time_factor'] / belt['real_time_factor'],
        'max_belt_speed_mps': belt['max_belt_speed_mps'],
        'simulated_s': belt['simulated_s'],
        'wall_s': belt['wall_s'],
        'physics_rate_hz': 500,
        **(robustness(args.perturbed, args.truths) if args.perturbed and args.truths else {}),
    }
    write_figures(args.json, result)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
