"""Command `export_dataset`: episode bags to time-aligned numpy arrays for training.

    export_dataset BAG [BAG ...] --output DIR [--rate 100]

Writes DIR/<episode>.npz per episode and DIR/index.json (format and resampling rule in
docs/DEMO_RECORDER.md and `demo_recorder.dataset`). A BAG that is a directory holding
episode bags (the recorder's output_dir) stands for all of them. Exit code 1 if any bag
was skipped (the reason is printed and kept in index.json), else 0.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from demo_recorder.dataset import DEFAULT_RATE_HZ, export_dataset


def expand(paths: list[Path]) -> list[Path]:
    """Bag paths, with a directory of bags (no .mcap of its own) replaced by its bags."""
    bags = []
    for path in paths:
        if path.is_dir() and not list(path.glob('*.mcap')):
            bags += sorted(child for child in path.iterdir()
                           if child.is_dir() and list(child.glob('*.mcap')))
        else:
            bags.append(path)
    return bags


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='export_dataset',
                                     description=__doc__.split('\n\n')[0])
    parser.add_argument('bags', nargs='+', type=Path, metavar='BAG')
    parser.add_argument('--output', type=Path, required=True)
    parser.add_argument('--rate', type=float, default=DEFAULT_RATE_HZ,
                        help='resampling rate in Hz (default %(default)s)')
    args = parser.parse_args(argv)
    if not args.rate > 0:
        parser.error('--rate must be > 0')
    index = export_dataset(expand(args.bags), args.output, args.rate)
    for episode in index['episodes']:
        print(f'{episode["file"]}: {episode["samples"]} samples, {episode["duration_s"]:.2f} s, '
              f'{episode["arrays"]}')
    for skipped in index['skipped']:
        print(f'skipped: {skipped["reason"]}', file=sys.stderr)
    print(f'{len(index["episodes"])} episodes in {args.output / "index.json"}')
    return 1 if index['skipped'] else 0


if __name__ == '__main__':
    raise SystemExit(main())
