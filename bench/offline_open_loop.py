"""Offline paths in the cell: the planner's batch paths run open loop in the simulated cell.

    source scripts/env.sh && nice -n 10 python bench/offline_open_loop.py \
        --json out/bench/offline_open_loop.json [--paths 100] [--truths 10] \
        [--truth-paths 10] [--workers 2]

The successor of bench/open_loop_task.py for the planner's paths (that one runs the
scripted seating motion). A batch is planned from the home configuration with the
planner's installed defaults (`generate_batch`, seed 0, through the seating via points,
each drawn in its tolerance box); each path runs open loop (`sim_bridge.open_loop`) on the
nominal world, and the first `--truth-paths` of them on each of `--truths` randomised
truths (sim seeds 0, 1, ...: never the held-out seeds from 1001 up). The scripted seating
motion runs on every world too, as the reference of where each strand goes into the
groove. No target: this measures how often an offline path from the simple belt model
seats the belt, the premise of the experiment.

Reported per world: successes of N, and for each failure where it failed: the strand(s)
not in the groove at the end (`+` counterclockwise of the line from the large pulley,
board +y; `-` the other), their final state, the waypoint at which the scripted motion
has that strand in the groove for good (`expected_at_waypoint`), that strand's state in
the offline path's run at that waypoint, and the last waypoint at which it was in the
groove (if ever); or, if both strands are in, what else failed (peak tension over the
limit, the large pulley, the height off the groove plane).
"""

from __future__ import annotations

import argparse
import collections
import multiprocessing
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from bench_output import write_figures

from belt_common.joint_path import JointPath
from belt_common.kinematics import Kinematics
from belt_description.robot import load_robot_config
from belt_planner.batch import generate_batch
from belt_planner.planner_config import load_planner_params
from sim_bridge.open_loop import STRANDS, run_joint_path, scripted_joint_path
from sim_bridge.truth import Randomisation, nominal_truth, sample_truth
from sim_bridge.world import SimWorld

_world: SimWorld | None = None
_kinematics: Kinematics | None = None


def _init_worker() -> None:
    global _world, _kinematics
    _world, _kinematics = SimWorld(), Kinematics()


def _reset(truth_seed: int | None) -> None:
    board = _world.nominal_board
    _world.reset(nominal_truth(board) if truth_seed is None
                 else sample_truth(board, truth_seed, Randomisation()))


def _run(job: tuple) -> dict:
    """One run in this worker's world: ('scripted', truth) or ('path', truth, index,
    times, positions, marks)."""
    kind, truth_seed = job[0], job[1]
    _reset(truth_seed)
    if kind == 'scripted':
        path, marks = scripted_joint_path(_world, _kinematics)
        index = None
    else:
        index, times, positions, marks = job[2:]
        path = JointPath(np.asarray(times), np.asarray(positions))
    run = run_joint_path(_world, path, marks)
    metrics = run.metrics
    return {'kind': kind, 'truth_seed': truth_seed, 'index': index, 'success': run.success,
            'seated': bool(metrics['seated']), 'seated_target': bool(metrics['seated_target']),
            'loops_other': bool(metrics['loops_other']),
            'peak_tension_n': round(float(metrics['peak_tension_n']), 2),
            'peak_tension_ok': bool(metrics['peak_tension_ok']),
            'max_height_off_groove_plane_mm': round(
                1e3 * float(metrics['max_height_off_groove_plane_m']), 2),
            'waypoint_tension_n': [round(float(t), 2) for t in run.mark_tension_n],
            'waypoint_strands': [{s: m[s]['state'] for s in STRANDS}
                                 for m in run.mark_strands],
            'final_strands': run.final_strands}


def strand_history(run: dict, strand: str) -> list[str]:
    """A strand's state at each waypoint, then after settling (index K: 'the goal')."""
    return ([m[strand] for m in run['waypoint_strands']]
            + [run['final_strands'][strand]['state']])


def hooked_at(run: dict) -> dict[str, int | None]:
    """Per strand, the first waypoint from which it stays in the groove to the end (K:
    only at the goal; None: not in the groove at the end)."""
    hooks = {}
    for strand in STRANDS:
        states = strand_history(run, strand)
        hooks[strand] = None
        for k in range(len(states) - 1, -1, -1):
            if states[k] != 'in_groove':
                break
            hooks[strand] = k
    return hooks


def where_it_failed(run: dict, reference: dict) -> list[dict]:
    """Why and where a failed run failed, against the scripted motion's run on its world."""
    expected = hooked_at(reference)
    places = []
    for strand in STRANDS:
        final = run['final_strands'][strand]
        if final['state'] == 'in_groove':
            continue
        states = strand_history(run, strand)
        inside = [k for k, state in enumerate(states) if state == 'in_groove']
        at = expected[strand]
        places.append({'strand': strand, 'final_state': final['state'],
                       'final_height_mm': final['height_mm'],
                       'expected_at_waypoint': at,
                       'state_at_that_waypoint': states[at] if at is not None else None,
                       'last_in_groove_at_waypoint': inside[-1] if inside else None})
    if not places:
        reasons = []
        if not run['peak_tension_ok']:
            reasons.append('peak tension over the limit')   # the value: `peak_tension_n`
        if not run['loops_other']:
            reasons.append('off the large pulley')
        if not reasons:
            reasons.append('belt off the groove plane')  # `max_height_off_groove_plane_mm`
        places.append({'strand': None, 'reason': '; '.join(reasons)})
    return places


def summary_line(place: dict) -> str:
    if place['strand'] is None:
        return place['reason']
    text = f'{place["strand"]} strand {place["final_state"]}'
    if place['expected_at_waypoint'] is not None:
        text += (f', expected in at waypoint {place["expected_at_waypoint"]} (was '
                 f'{place["state_at_that_waypoint"]})')
    if place['last_in_groove_at_waypoint'] is not None:
        text += f', lost after waypoint {place["last_in_groove_at_waypoint"]}'
    return text


def open_loop(paths, truths: list[int | None], paths_per_truth: dict, workers: int,
              progress=None) -> dict:
    """Run `paths` (batch PathResults) on each truth (None = nominal), the first
    paths_per_truth[truth] of them, plus the scripted motion on each; the figures."""
    jobs = []
    for truth in truths:
        jobs.append(('scripted', truth))
        for result in paths[:paths_per_truth[truth]]:
            marks = [float(result.times[t]) for t in result.waypoint_steps]
            jobs.append(('path', truth, result.index, result.times.tolist(),
                         result.positions.tolist(), marks))
    context = multiprocessing.get_context('spawn')
    with ProcessPoolExecutor(workers, mp_context=context, initializer=_init_worker) as pool:
        runs = []
        for done, run in enumerate(pool.map(_run, jobs), start=1):
            runs.append(run)
            if progress:
                progress(done, len(jobs), run)
    worlds = {}
    for truth in truths:
        reference = next(r for r in runs if r['kind'] == 'scripted' and r['truth_seed'] == truth)
        offline = [r for r in runs if r['kind'] == 'path' and r['truth_seed'] == truth]
        failures = []
        for run in offline:
            if not run['success']:
                places = where_it_failed(run, reference)
                failures.append({'index': run['index'], 'peak_tension_n': run['peak_tension_n'],
                                 'where': places,
                                 'summary': '; '.join(summary_line(p) for p in places)})
        worlds['nominal' if truth is None else f'truth_{truth}'] = {
            'truth_seed': truth, 'successes': sum(r['success'] for r in offline),
            'runs': len(offline),
            'scripted_motion': {'success': reference['success'],
                                'peak_tension_n': reference['peak_tension_n'],
                                'strand_in_groove_from_waypoint': hooked_at(reference)},
            'failure_summary': dict(collections.Counter(f['summary'] for f in failures)
                                    .most_common()),
            'failures': failures,
            'peak_tension_n': {'median': float(np.median([r['peak_tension_n']
                                                          for r in offline])),
                               'max': float(max(r['peak_tension_n'] for r in offline))}}
    return worlds


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--json', type=Path, required=True)
    parser.add_argument('--paths', type=int, default=100, help='batch paths (nominal world)')
    parser.add_argument('--truths', type=int, default=10, help='randomised truths, seeds 0..')
    parser.add_argument('--truth-paths', type=int, default=10,
                        help='paths run on each randomised truth')
    parser.add_argument('--workers', type=int, default=2)
    args = parser.parse_args(argv)
    if args.truths > 1000:
        parser.error('truth seeds must stay below 1000 (the held-out seeds are reserved)')
    started = time.monotonic()
    with tempfile.TemporaryDirectory() as scratch:
        batch = generate_batch(load_planner_params(), load_robot_config().home,
                               Path(scratch) / 'batch', count=args.paths, seed=0,
                               workers=args.workers)
    paths = [r for r in batch.paths if r.success]
    truths = [None] + list(range(args.truths))
    per_truth = {None: len(paths), **{t: min(args.truth_paths, len(paths))
                                      for t in range(args.truths)}}

    def progress(done: int, total: int, run: dict) -> None:
        print(f'{done}/{total} {run["kind"]} truth={run["truth_seed"]} path={run["index"]} '
              f'success={run["success"]} peak={run["peak_tension_n"]} N', file=sys.stderr,
              flush=True)

    worlds = open_loop(paths, truths, per_truth, args.workers, progress)
    randomised = [w for key, w in worlds.items() if key != 'nominal']
    figures = {
        'batch_written': batch.written, 'batch_requested': batch.requested,
        'offline_open_loop_success_nominal': worlds['nominal']['successes']
        / max(worlds['nominal']['runs'], 1),
        'offline_open_loop_success_randomised': sum(w['successes'] for w in randomised)
        / max(sum(w['runs'] for w in randomised), 1),
        'scripted_motion_success':
            f"{sum(w['scripted_motion']['success'] for w in worlds.values())}/{len(worlds)}",
        'worlds': worlds, 'wall_time_s': round(time.monotonic() - started, 1)}
    write_figures(args.json, figures, shown={
        key: figures[key] for key in ('batch_written', 'offline_open_loop_success_nominal',
                                      'offline_open_loop_success_randomised',
                                      'scripted_motion_success')}
        | {'nominal_failures': worlds['nominal']['failure_summary']})
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
