"""Benchmark of behaviour cloning: training, inference and path generation on 110
demonstrations, against baselines measured in the same run.

    source scripts/env.sh && python bench/policy.py --json out/bench/policy.json

Data (bc_policy.synthetic, seeded): 10 "human" demonstrations (offline path from a random
start near the grasp point + a correction bump of 4-8 mm) and 100 further offline paths,
from which `training_set` makes 100 virtual demonstrations (Chebyshev fit + a pure
correction of a training demonstration). 2 of the 10 human demonstrations are held out
for validation (never trained on, their corrections never used), so training sees 8 human
+ 100 virtual. The installed config/policy.yaml is used unchanged.

Figures (the issue's targets in brackets):
- train_s: wall time of `train` [<= 60 s];
- val_rmse_mm: mean rollout RMSE against the 2 held-out demonstrations; baseline: replaying
  the training demonstration whose start is nearest (what a lookup without a policy does);
- inference_p99_ms: one policy step (a batch of one state) [<= 1 ms];
- path_generation_ms: median of a full `~/generate_path` computation (rollout, smoothing,
  timing, IK to a joint trajectory) from the grasp pose [<= 50 ms]; baseline: the belt
  planner's SCO plan from the same pose (what the policy replaces at run time).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch
from bench_output import write_figures
from scipy.spatial.transform import Rotation

from bc_policy import metrics, synthetic
from bc_policy.model import policy_state
from bc_policy.policy_config import load_policy_config
from bc_policy.rollout import generate
from bc_policy.training import evaluate, stepped_path, train, training_set
from belt_common.kinematics import Kinematics
from belt_description.task_board import load_task_board


def nearest_start_baseline(train_demos, validation_demos, config) -> float:
    """Mean RMSE (mm) of replaying the training demonstration with the nearest start."""
    train_paths = [stepped_path(d, config.data) for d in train_demos]
    starts = np.array([p.base_p_tool[0] for p in train_paths])
    errors = []
    for demonstration in validation_demos:
        path = stepped_path(demonstration, config.data)
        nearest = int(np.argmin(np.linalg.norm(starts - path.base_p_tool[0], axis=1)))
        errors.append(metrics.rmse(train_paths[nearest].base_p_tool, path.base_p_tool))
    return 1000.0 * float(np.mean(errors))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--json', type=Path, required=True)
    parser.add_argument('--repeats', type=int, default=20, help='path generations timed')
    args = parser.parse_args()

    board, kinematics = load_task_board(), Kinematics()
    base_T_home = kinematics.frame_pose(kinematics.config.home)
    base_p_pulley = board.base_T_pulley(board.target)[:3, 3]
    task = synthetic.task_from_board(board, Rotation.from_matrix(base_T_home[:3, :3]).as_quat())
    human = synthetic.demonstrations(task, 10, seed=0, amplitude=(0.004, 0.008))
    offline = synthetic.offline_paths(task, 100, seed=1)
    config = load_policy_config()
    data = training_set(human, offline, config)
    print(f'{len(data.train)} training demonstrations ({len(data.virtual)} virtual), '
          f'{len(data.validation)} held out', file=sys.stderr)

    started = time.perf_counter()
    policy, report = train(data.train, data.validation, base_p_pulley, config)
    train_s = time.perf_counter() - started
    validation = evaluate(policy, data.validation, base_p_pulley)
    val_rmse = float(np.mean([row['rmse_mm'] for row in validation]))
    baseline_rmse = nearest_start_baseline(data.train, data.validation, config)

    torch.set_num_threads(1)  # as the node runs it
    # The first step's state, as the rollout builds it (with the progress, 0, if it has one).
    state = policy_state(config.model, base_T_home[:3, 3] - base_p_pulley, np.zeros(1))
    for _ in range(100):
        policy.predict(state)
    step_times = []
    for _ in range(2000):
        began = time.perf_counter()
        policy.predict(state)
        step_times.append(time.perf_counter() - began)

    generation_times, rollout_steps = [], 0
    for _ in range(args.repeats):
        began = time.perf_counter()
        path, joint_path, result = generate(policy, base_T_home, base_p_pulley, kinematics,
                                            kinematics.config.home)
        generation_times.append(time.perf_counter() - began)
        rollout_steps = result.steps

    from belt_planner.offline_planner import OfflinePlanner
    from belt_planner.planner_config import load_planner_params
    planner = OfflinePlanner(load_planner_params(), kinematics, board)
    plan_times = []
    for _ in range(5):
        plan = planner.plan(kinematics.config.home)
        plan_times.append(plan.solve_time)

    fits = {id(v.fit): v.fit for v in data.virtual}.values()
    generation_ms = 1000.0 * float(np.median(generation_times))
    planner_ms = 1000.0 * float(np.median(plan_times))
    figures = {
        'demonstrations': len(data.train) + len(data.validation),
        'train_demonstrations': len(data.train),
        'validation_demonstrations': len(data.validation),
        'training_samples': policy.summary['training_samples'],
        'virtual_fit_degree_range': [min(f.degree for f in fits), max(f.degree for f in fits)],
        'virtual_fit_holdout_rmse_mm_max': 1000.0 * max(float(f.holdout_rmse[f.degree - 1])
                                                        for f in fits),
        'train_s': train_s,
        'epochs': report.epochs,
        'kept_epoch': report.kept_epoch,
        'val_rmse_mm': val_rmse,
        'val_frechet_mm': float(np.mean([row['frechet_mm'] for row in validation])),
        'baseline_nearest_demo_rmse_mm': baseline_rmse,
        'val_rmse_ratio_vs_baseline': val_rmse / baseline_rmse,
        'inference_p50_ms': 1000.0 * float(np.percentile(step_times, 50)),
        'inference_p99_ms': 1000.0 * float(np.percentile(step_times, 99)),
        'path_generation_ms': generation_ms,
        'path_generation_p99_ms': 1000.0 * float(np.percentile(generation_times, 99)),
        'path_rollout_steps': rollout_steps,
        'path_poses': len(path),
        'baseline_planner_solve_ms': planner_ms,
        'planner_success': bool(plan.success),
        'path_generation_speedup_vs_planner': planner_ms / generation_ms,
        'targets': {'train_s': 60.0, 'inference_p99_ms': 1.0, 'path_generation_ms': 50.0},
    }
    figures['meets_targets'] = bool(figures['train_s'] <= 60.0
                                    and figures['inference_p99_ms'] <= 1.0
                                    and figures['path_generation_ms'] <= 50.0)
    write_figures(args.json, figures)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
