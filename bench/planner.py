"""Benchmark of the belt planner on the task: a grid of target pulleys, SCO against SLSQP,
a batch, and the batch's paths open loop in the simulated cell.

    source scripts/env.sh && nice -n 10 python bench/planner.py --json out/bench/planner.json \
        [--grid-step 2.0] [--baseline-tasks 10] [--batch 100] [--workers 2] [--open-loop 100]

Tasks: target-pulley offsets on a square grid (`--grid-step` mm) strictly inside the
region the planner accepts (a 20 mm disc), each request with its waypoints (the seating
via points about that pulley) drawn in their tolerance boxes (seed (1, task index)). Each
request goes through the planner as a user's would: the feasibility checks refuse it
(timed from the call to the refusal) or it is solved and independently verified. Reported:
`feasible_success_rate` (verified paths of the requests that pass the checks),
`infeasible_refusal_ms_p99`, `median_s` / `p90_s` (the whole request: checks, seeds, SCO,
verification) and the refusals by cause.

Baseline: on the first `--baseline-tasks` feasible requests, SciPy's SLSQP solves the same
problem from the same seed (the SCO's first: the inverse kinematics of the seating curve),
with the same variables, cost, bounds and constraint functions (collision as each
timestep's smallest signed distance, since SLSQP needs a fixed number of constraints; the
unweighted path length, which has the same constrained optimum), judged by the same
independent check. `speedup_vs_baseline` = median SLSQP time / median SCO time on those
tasks (solver time only, for both).

Then a `--batch` path batch in `--workers` worker processes is timed, and the first
`--open-loop` of its paths run open loop on the nominal simulated world
(`offline_open_loop_success_nominal`; bench/offline_open_loop.py measures more).
"""

from __future__ import annotations

import argparse
import collections
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from bench_output import write_figures
from offline_open_loop import open_loop
from scipy.optimize import minimize

from belt_description.robot import load_robot_config
from belt_planner.batch import generate_batch
from belt_planner.offline_planner import MAX_TARGET_OFFSET, OfflinePlanner
from belt_planner.planner_config import load_planner_params, solver_settings
from belt_planner.problem import BeltPathProblem, PlanningError
from belt_planner.trajopt import SequentialConvexOptimizer


def grid_offsets(step: float) -> list[np.ndarray]:
    """Board-frame (x, y) offsets on a square grid strictly inside the accepted disc."""
    values = np.arange(-MAX_TARGET_OFFSET, MAX_TARGET_OFFSET + 1e-12, step)
    return [np.array([x, y]) for x in values for y in values
            if np.hypot(x, y) <= MAX_TARGET_OFFSET - 1e-6]


def slsqp_solve(planner: OfflinePlanner, request) -> tuple[bool, float, int]:
    """The request's problem with scipy.optimize.minimize(method='SLSQP') from the SCO's
    first seed; (passed the independent check, seconds, iterations)."""
    config, task, evaluator = planner.config, request.task, request.evaluator
    problem = BeltPathProblem(evaluator, config, task)
    _, seed = next(planner.seeds(request, problem))
    evaluator.focus(seed, config.collision.d_check + 0.1)   # the same broad phase as the SCO's
    # SLSQP keeps constraints hard, so the cost's weight (which balances the SCO's penalties)
    # does not move its optimum; unweighted, its convergence test suits the problem best.
    P = problem.cost_hessian / config.path.length_weight
    T, dof = problem.T, problem.dof
    cache: dict[bytes, dict] = {}

    def evaluate(x: np.ndarray) -> dict:
        key = x.tobytes()
        if key not in cache:
            cache.clear()
            blocks = {b.kind: b for b in problem.constraints(x, True)}
            state = evaluator.evaluate(x.reshape(T, dof), True, config.collision.d_check)
            # Collision: each timestep's closest pair, capped at d_check (a fixed count).
            clearance = config.collision.d_check - config.collision.d_safe
            values, rows = np.full(T - 1, clearance), np.zeros((T - 1, x.size))
            for t in range(1, T):
                if state.contacts[t]:
                    distance, gradient = min(state.contacts[t], key=lambda c: c[0])
                    values[t - 1] = distance - config.collision.d_safe
                    rows[t - 1, t * dof:(t + 1) * dof] = gradient
            cache[key] = {
                'eq': np.concatenate([blocks['waypoint'].values, blocks['goal'].values]),
                'eq_jac': np.vstack([blocks['waypoint'].jacobian.toarray(),
                                     blocks['goal'].jacobian.toarray()]),
                # SLSQP wants g(x) >= 0; the blocks hold g(x) <= 0.
                'ineq': np.concatenate([-blocks['orientation'].values, -blocks['force'].values,
                                        values]),
                'ineq_jac': np.vstack([-blocks['orientation'].jacobian.toarray(),
                                       -blocks['force'].jacobian.toarray(), rows])}
        return cache[key]

    bounds = list(zip(problem.lower, problem.upper))
    started = time.perf_counter()
    result = minimize(lambda x: 0.5 * x @ (P @ x), seed.ravel(), jac=lambda x: P @ x,
                      method='SLSQP', bounds=bounds,
                      constraints=[{'type': 'eq', 'fun': lambda x: evaluate(x)['eq'],
                                    'jac': lambda x: evaluate(x)['eq_jac']},
                                   {'type': 'ineq', 'fun': lambda x: evaluate(x)['ineq'],
                                    'jac': lambda x: evaluate(x)['ineq_jac']}],
                      options={'maxiter': 200, 'ftol': 1e-6})
    elapsed = time.perf_counter() - started
    Q = np.clip(result.x, problem.lower, problem.upper).reshape(T, dof)
    positions = np.array([planner.kinematics.frame_pose(q)[:3, 3] for q in Q])
    path = planner.time_path(Q, task.board.seating_motion.speed, positions)
    check = planner.verify(path, task, evaluator, request.belt)
    return bool(check.passed), elapsed, int(result.nit)


def sco_solve(planner: OfflinePlanner, request) -> tuple[bool, float]:
    """The SCO alone on the same problem and seed as `slsqp_solve`, for the ratio."""
    config, task, evaluator = planner.config, request.task, request.evaluator
    problem = BeltPathProblem(evaluator, config, task)
    _, seed = next(planner.seeds(request, problem))
    evaluator.focus(seed, config.collision.d_check + 0.1)
    optimizer = SequentialConvexOptimizer(problem.cost_hessian, problem.lower, problem.upper,
                                          problem.constraints, solver_settings(config))
    result = optimizer.solve(seed.ravel())
    Q = result.x.reshape(problem.T, problem.dof)
    positions = np.array([planner.kinematics.frame_pose(q)[:3, 3] for q in Q])
    path = planner.time_path(Q, task.board.seating_motion.speed, positions)
    check = planner.verify(path, task, evaluator, request.belt)
    return bool(result.success and check.passed), result.solve_time


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--json', type=Path, required=True, help='write the figures here')
    parser.add_argument('--grid-step', type=float, default=2.0, help='mm between offsets')
    parser.add_argument('--baseline-tasks', type=int, default=10)
    parser.add_argument('--batch', type=int, default=100, help='paths in the timed batch')
    parser.add_argument('--workers', type=int, default=2)
    parser.add_argument('--open-loop', type=int, default=100,
                        help='batch paths run open loop on the nominal sim world (0: none)')
    args = parser.parse_args(argv)

    config = load_planner_params()
    planner = OfflinePlanner(config)
    home = load_robot_config().home
    board = planner.board
    base_p_pulley = board.base_T_pulley(board.target)[:3, 3]
    planner.plan(home)  # warm up: imports, the nominal board's collision model
    offsets = grid_offsets(args.grid_step * 1e-3)
    refusal_ms, causes, plan_times, passed, failures, feasible = [], collections.Counter(), \
        [], [], [], []
    # CPU seconds of this process beside the wall clock: on a loaded machine they are the
    # nearer estimate of what a quiet one measures.
    refusal_cpu_ms, plan_cpu = [], []
    for index, offset in enumerate(offsets):
        target = base_p_pulley + board.base_T_board[:3, :3] @ np.append(offset, 0.0)
        started, cpu = time.perf_counter(), time.process_time()
        try:
            plan = planner.plan(home, target, rng=np.random.default_rng([1, index]))
        except PlanningError as error:
            refusal_ms.append((time.perf_counter() - started) * 1e3)
            refusal_cpu_ms.append((time.process_time() - cpu) * 1e3)
            causes[error.cause] += 1
            continue
        feasible.append((index, target))
        plan_times.append(plan.plan_time)
        plan_cpu.append(time.process_time() - cpu)
        passed.append(plan.success)
        if not plan.success:
            failures.append({'offset_mm': np.round(offset * 1e3, 2).tolist(),
                             'message': plan.message})
        print(f'task {index:3d} offset {np.round(offset * 1e3, 1)} mm: '
              f'{"ok  " if plan.success else "FAIL"} {plan.plan_time:6.3f} s ({plan.seed}, '
              f'{plan.iterations} QPs)', file=sys.stderr, flush=True)

    sco_times, sco_passed, slsqp_times, slsqp_passed = [], [], [], []
    for index, target in feasible[:args.baseline_tasks]:
        request = planner.check(home, target, rng=np.random.default_rng([1, index]))
        ok, seconds = sco_solve(planner, request)
        sco_passed.append(ok)
        sco_times.append(seconds)
        ok, seconds, iterations = slsqp_solve(planner, request)
        slsqp_passed.append(ok)
        slsqp_times.append(seconds)
        print(f'baseline task {index:3d}: SCO {sco_times[-1]:6.3f} s | SLSQP '
              f'{"ok " if ok else "FAIL"} {seconds:7.3f} s ({iterations} iterations)',
              file=sys.stderr, flush=True)

    with tempfile.TemporaryDirectory() as scratch:
        summary = generate_batch(config, home, Path(scratch) / 'batch', count=args.batch,
                                 seed=0, workers=args.workers)
    open_loop_figures = {}
    if args.open_loop:
        paths = [r for r in summary.paths if r.success][:args.open_loop]
        worlds = open_loop(paths, [None], {None: len(paths)}, args.workers)
        open_loop_figures = {
            'offline_open_loop_success_nominal': worlds['nominal']['successes']
            / max(worlds['nominal']['runs'], 1),
            'offline_open_loop_runs': worlds['nominal']['runs'],
            'offline_open_loop_failures': worlds['nominal']['failure_summary']}
    figures = {
        'tasks': len(offsets),
        'grid_step_mm': args.grid_step,
        'feasible': len(feasible),
        'refused': len(refusal_ms),
        'refusals_by_cause': dict(causes.most_common()),
        'feasible_success_rate': float(np.mean(passed)) if passed else 0.0,
        'failures': failures,
        'infeasible_refusal_ms_p99': float(np.percentile(refusal_ms, 99)) if refusal_ms else 0.0,
        'infeasible_refusal_ms_max': float(max(refusal_ms, default=0.0)),
        'infeasible_refusal_cpu_ms_p99': float(np.percentile(refusal_cpu_ms, 99))
        if refusal_cpu_ms else 0.0,
        'median_s': float(np.median(plan_times)),
        'p90_s': float(np.percentile(plan_times, 90)),
        'median_cpu_s': float(np.median(plan_cpu)),
        'p90_cpu_s': float(np.percentile(plan_cpu, 90)),
        'baseline_tasks': len(slsqp_times),
        'sco_median_solve_s': float(np.median(sco_times)),
        'baseline_median_s': float(np.median(slsqp_times)),
        'baseline_success_rate': float(np.mean(slsqp_passed)),
        'speedup_vs_baseline': float(np.median(slsqp_times) / np.median(sco_times)),
        'batch100_wall_s': float(summary.wall_time),
        'batch_written': summary.written,
        'batch_size': args.batch,
        'workers': args.workers,
        **open_loop_figures,
    }
    write_figures(args.json, figures)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
