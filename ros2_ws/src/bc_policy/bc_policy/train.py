"""Console script `train`: a behaviour-cloning policy from demonstrations, into a checkpoint.

    train --dataset demos_dataset/ [--dataset more/] [--offline-bag offline_paths/batch_0]
          --output policy.safetensors [--config policy.yaml] [--virtual-count 100]
          [--report train_report.json]

Human demonstrations come from demo_recorder dataset exports (`--dataset`, repeatable);
offline paths for the virtual demonstrations from belt_planner batch bags
(`--offline-bag`, repeatable) and from the training demonstrations' own offline
references. The states are relative to each demonstration's measured target pulley (its
`target_pulley_position`; `data.pulley: nominal`, or a demonstration without one: the task
board's, belt_description config). Prints the fit degrees, the training summary and the
validation metrics; `--report` writes them as JSON.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bc_policy.demonstrations import load_dataset, read_offline_paths
from bc_policy.policy_config import PolicyConfig, load_policy_config
from bc_policy.tool_path import ToolPath
from bc_policy.training import evaluate, train, training_set
from belt_description.config import ConfigError
from belt_description.task_board import load_task_board


def target_pulley_position() -> np.ndarray:
    """The task board's (nominal) target pulley, base frame."""
    board = load_task_board()
    return board.base_T_pulley(board.target)[:3, 3]


@dataclass(frozen=True)
class TrainingOutcome:
    """What `train_policy` made: the checkpoint and how well it fits."""
    checkpoint: Path
    human: int                        # human demonstrations read
    trained_on: list[str]             # their names (the training part)
    validated_on: list[str]           # the held-out part's
    virtual: int                      # virtual demonstrations made
    validation_rmse_mm: float
    kept_epoch: int
    epochs: int
    train_seconds: float
    validation: list[dict]            # per held-out human demonstration: name, metrics (mm)
    report: dict                      # the JSON report: summary, history, validation


def train_policy(datasets: list[Path], offline: list[ToolPath], output: Path,
                 config: PolicyConfig | None = None, progress: bool = False,
                 log: Callable[[str], None] = lambda text: None) -> TrainingOutcome:
    """Train a policy on the datasets' human demonstrations and virtual ones made from the
    offline paths `offline` (config.virtual.count of them), save it to `output` and return
    how it did.

    Raises ConfigError, ValueError or OSError saying why it could not.
    """
    config = config or load_policy_config()
    human = [d for directory in datasets for d in load_dataset(directory)]
    data = training_set(human, offline, config)
    pulley = target_pulley_position()
    degrees = [v.fit.degree for v in data.virtual]
    if degrees:
        fits = {id(v.fit): v.fit for v in data.virtual}.values()
        log(f'{len(data.virtual)} virtual demonstrations from {len(fits)} offline paths: fit '
            f'degree {min(degrees)}-{max(degrees)} (median {int(np.median(degrees))}), '
            f'held-out RMSE up to {1000 * max(f.holdout_rmse[f.degree - 1] for f in fits):.4f} '
            'mm at the chosen degrees')
    log(f'training on {len(data.train)} demonstrations, validating on '
        f'{len(data.validation)} held-out human demonstrations')
    policy, report = train(data.train, data.validation, pulley, config, progress=progress)
    policy.summary['virtual_fit_degrees'] = degrees
    output.parent.mkdir(parents=True, exist_ok=True)
    policy.save(output)
    validation = evaluate(policy, data.validation, pulley)
    return TrainingOutcome(
        checkpoint=output, human=len(human), virtual=len(data.virtual),
        trained_on=[d.name for d in data.train[:len(data.train) - len(data.virtual)]],
        validated_on=[d.name for d in data.validation],
        validation_rmse_mm=report.validation_rmse_mm, kept_epoch=report.kept_epoch,
        epochs=report.epochs, train_seconds=report.train_seconds, validation=validation,
        report={'summary': policy.summary, 'history': report.history,
                'validation': validation})


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--dataset', action='append', required=True, type=Path,
                        help='demo_recorder dataset directory (index.json + .npz); repeatable')
    parser.add_argument('--offline-bag', action='append', default=[], type=Path,
                        help='belt_planner batch bag with /offline/path messages; repeatable')
    parser.add_argument('--output', required=True, type=Path, help='checkpoint to write')
    parser.add_argument('--config', type=Path, help='policy YAML (default: installed policy.yaml)')
    parser.add_argument('--virtual-count', type=int, help='virtual demonstrations '
                        '(default: virtual.count)')
    parser.add_argument('--report', type=Path, help='write the training report as JSON')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')
    args = parser.parse_args(argv)
    try:
        config = load_policy_config(args.config)
        if args.virtual_count is not None:
            config = config.replace('virtual', count=args.virtual_count)
        offline = [path for bag in args.offline_bag for path in read_offline_paths(bag)]
        outcome = train_policy(args.dataset, offline, args.output, config,
                               progress=not args.quiet, log=print)
    except (ConfigError, ValueError, OSError) as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
    print(f'validation RMSE {outcome.validation_rmse_mm:.2f} mm, network kept at epoch '
          f'{outcome.kept_epoch} of {outcome.epochs} ({outcome.train_seconds:.1f} s); '
          f'checkpoint {args.output}')
    for row in outcome.validation:
        print(f'  {row["name"]}: RMSE {row["rmse_mm"]:.2f} mm, Frechet '
              f'{row["frechet_mm"]:.2f} mm, end {row["end_error_mm"]:.2f} mm')
    if args.report:
        args.report.parent.mkdir(parents=True, exist_ok=True)
        args.report.write_text(json.dumps(outcome.report, indent=2))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
