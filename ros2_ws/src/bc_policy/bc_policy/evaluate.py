"""Console script `evaluate`: a policy checkpoint against (held-out) human demonstrations.

    evaluate --policy policy.safetensors --dataset held_out_dataset/ [--json metrics.json]

Rolls the policy out from each demonstration's start (towards the pulley the demonstration
measured, for a policy trained with `data.pulley: measured`) and compares the path with the
demonstration after arc-length resampling: RMSE, DTW (per point) and discrete Frechet in
mm, the end-point error in mm and the final orientation error in degrees.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from bc_policy.demonstrations import load_dataset
from bc_policy.model import Policy
from bc_policy.train import target_pulley_position
from bc_policy.training import evaluate
from belt_description.config import ConfigError

METRICS = ('rmse_mm', 'dtw_mm_per_point', 'frechet_mm', 'end_error_mm',
           'end_orientation_error_deg')


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--policy', required=True, type=Path, help='checkpoint (.safetensors)')
    parser.add_argument('--dataset', action='append', required=True, type=Path,
                        help='demo_recorder dataset directory; repeatable')
    parser.add_argument('--json', type=Path, help='write the metrics as JSON')
    args = parser.parse_args(argv)
    try:
        policy = Policy.load(args.policy)
        demonstrations = [d for directory in args.dataset for d in load_dataset(directory)]
        rows = evaluate(policy, demonstrations, target_pulley_position())
    except (ConfigError, ValueError, OSError) as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
    print(f'{"demonstration":<28}' + ''.join(f'{name:>26}' for name in METRICS))
    for row in rows:
        print(f'{row["name"]:<28}' + ''.join(f'{row[name]:>26.3f}' for name in METRICS)
              + ('' if row['converged'] else '  (did not converge)'))
    means = {name: float(np.mean([row[name] for row in rows])) for name in METRICS}
    print(f'{"mean":<28}' + ''.join(f'{means[name]:>26.3f}' for name in METRICS))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({'policy': str(args.policy), 'mean': means,
                                         'demonstrations': rows}, indent=2))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
