"""Benchmark of the belt planner: the SCO on a seeded task set against SciPy's SLSQP.

    .venv/bin/python bench/planner.py --json out/bench/planner.json [--tasks 20]

Run inside the workspace environment (`source scripts/env.sh`). Each task is the nominal
belt task with waypoints randomised as batch generation does (seed = task index). For
every task the SCO (OSQP subproblems) and, as the baseline in the same run, SciPy's
SLSQP solve the same problem: same variables, cost, bounds, seed and constraint
functions (collision as each timestep's smallest signed distance, since SLSQP needs a
fixed number of constraints; the unweighted path length, which has the same constrained
optimum). Both answers are judged by the same independent check.
Finally a 100-path batch is generated in worker processes and timed.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from bench_output import write_figures
from scipy.optimize import minimize

from belt_description.robot import load_robot_config
from belt_planner.batch import generate_batch
from belt_planner.offline_planner import OfflinePlanner
from belt_planner.planner_config import load_planner_config
from belt_planner.problem import BeltPathProblem


def slsqp_solve(planner: OfflinePlanner, waypoints) -> tuple[bool, float, int]:
    """The same task with scipy.optimize.minimize(method='SLSQP'); (passed, seconds, nit)."""
    config = planner.config
    task, evaluator = planner.task(planner.kinematics.config.home, waypoints=waypoints)
    problem = BeltPathProblem(evaluator, config, task)
    seed = problem.seed().ravel()
    # SLSQP keeps constraints hard, so the cost's weight (which balances the SCO's penalties)
    # does not move its optimum; unweighted, its convergence test suits the problem best.
    P = problem.cost_hessian / config.length_weight
    T, dof = problem.T, problem.dof
    cache: dict[bytes, dict] = {}

    def evaluate(x: np.ndarray) -> dict:
        key = x.tobytes()
        if key not in cache:
            cache.clear()
            blocks = {b.kind: b for b in problem.constraints(x, True)}
            state = evaluator.evaluate(x.reshape(T, dof), True, config.d_check)
            # Collision: each timestep's closest pair, capped at d_check (a fixed count).
            values, rows = np.full(T - 1, config.d_check - config.d_safe), np.zeros((T - 1, x.size))
            for t in range(1, T):
                if state.contacts[t]:
                    distance, gradient = min(state.contacts[t], key=lambda c: c[0])
                    values[t - 1] = distance - config.d_safe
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
    result = minimize(lambda x: 0.5 * x @ (P @ x), seed, jac=lambda x: P @ x, method='SLSQP',
                      bounds=bounds,
                      constraints=[{'type': 'eq', 'fun': lambda x: evaluate(x)['eq'],
                                    'jac': lambda x: evaluate(x)['eq_jac']},
                                   {'type': 'ineq', 'fun': lambda x: evaluate(x)['ineq'],
                                    'jac': lambda x: evaluate(x)['ineq_jac']}],
                      options={'maxiter': 200, 'ftol': 1e-6})
    elapsed = time.perf_counter() - started
    Q = np.clip(result.x, problem.lower, problem.upper).reshape(T, dof)
    check = planner.verify(planner.time_path(Q), task, evaluator, problem.belt)
    return bool(check.passed), elapsed, int(result.nit)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--json', type=Path, required=True, help='write the figures here')
    parser.add_argument('--tasks', type=int, default=20)
    parser.add_argument('--batch', type=int, default=100, help='paths in the timed batch')
    parser.add_argument('--workers', type=int, default=2)
    args = parser.parse_args(argv)

    config = load_planner_config()
    planner = OfflinePlanner(config)
    home = load_robot_config().home
    sco_times, sco_passed, slsqp_times, slsqp_passed = [], [], [], []
    for index in range(args.tasks):
        waypoints = planner.random_waypoints(np.random.default_rng(index))
        plan = planner.plan(home, waypoints=waypoints)
        sco_times.append(plan.solve_time)
        sco_passed.append(plan.success)
        passed, seconds, iterations = slsqp_solve(planner, waypoints)
        slsqp_times.append(seconds)
        slsqp_passed.append(passed)
        print(f'task {index:2d}: SCO {"ok " if plan.success else "FAIL"} {plan.solve_time:6.3f} s'
              f' ({plan.iterations} QPs) | SLSQP {"ok " if passed else "FAIL"} {seconds:7.3f} s'
              f' ({iterations} iterations)', file=sys.stderr, flush=True)

    with tempfile.TemporaryDirectory() as scratch:
        summary = generate_batch(config, home, Path(scratch) / 'batch', count=args.batch,
                                 seed=0, workers=args.workers)
    figures = {
        'tasks': args.tasks,
        'success_rate': float(np.mean(sco_passed)),
        'median_s': float(np.median(sco_times)),
        'p90_s': float(np.percentile(sco_times, 90)),
        'baseline_median_s': float(np.median(slsqp_times)),
        'baseline_success_rate': float(np.mean(slsqp_passed)),
        'speedup_vs_baseline': float(np.median(slsqp_times) / np.median(sco_times)),
        'batch100_wall_s': float(summary.wall_time),
        'batch_written': summary.written,
        'batch_size': args.batch,
        'workers': args.workers,
    }
    write_figures(args.json, figures)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
