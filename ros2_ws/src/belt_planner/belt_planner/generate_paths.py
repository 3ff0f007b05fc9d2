"""Console script `generate_paths`: a batch of offline belt paths into a rosbag2 bag.

    generate_paths --count 100 --seed 0 --workers 2 --output offline_paths/batch_0
    generate_paths --count 5000 --ray auto --workers 64 --output offline_paths/batch_1

Uses the planner's parameters (their schema's defaults, with --config's entries for node
`planner` on top), starting from the robot's home configuration
(the task's grasp pose) unless --start gives six joint angles. With --ray the paths are
planned by `--workers` Ray actors of that cluster ('auto': the one of `ray start` on this
machine; 'local': one started here) and come back to this process, which writes the bag.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
from tqdm import tqdm

from belt_common.bags import BagError
from belt_description.config import ConfigError
from belt_description.robot import load_robot_config
from belt_planner.batch import generate_batch
from belt_planner.planner_config import load_planner_params


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--config', help='a parameter file for node planner, over the defaults')
    parser.add_argument('--count', type=int, help='number of paths (default: batch.count)')
    parser.add_argument('--seed', type=int, help='randomisation seed (default: batch.seed)')
    parser.add_argument('--workers', type=int,
                        help='worker processes, or Ray actors (default: batch.workers)')
    parser.add_argument('--ray', metavar='ADDRESS',
                        help="plan on the Ray cluster at ADDRESS ('auto', 'local' or "
                        "host:port); without it no Ray process is started")
    parser.add_argument('--start', type=float, nargs=6, metavar='Q',
                        help='start joint angles, driver order (default: home)')
    parser.add_argument('--output', required=True, help='bag directory to create')
    args = parser.parse_args(argv)
    try:
        config = load_planner_params(args.config)
        q_start = np.array(args.start) if args.start else load_robot_config().home
        with tqdm(total=args.count or config.batch.count, unit='path',
                  desc='offline paths') as bar:
            def progress(done: int, written: int, total: int) -> None:
                bar.update(done - bar.n)
                bar.set_postfix(written=written)
            summary = generate_batch(config, q_start, args.output, count=args.count,
                                     seed=args.seed, workers=args.workers,
                                     ray_address=args.ray, progress=progress)
    except (ConfigError, BagError, ValueError, ConnectionError) as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
    for index, reason in sorted(summary.failures.items()):
        print(f'path {index} failed: {reason}', file=sys.stderr)
    print(f'{summary.written} of {summary.requested} paths written to {summary.bag} in '
          f'{summary.wall_time:.1f} s (median solve {np.median(summary.solve_times):.3f} s)')
    return 0 if summary.written else 1


if __name__ == '__main__':
    raise SystemExit(main())
