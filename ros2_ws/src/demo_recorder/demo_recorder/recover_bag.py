"""Command `recover_bag`: make an interrupted or damaged episode bag readable again.

    recover_bag BAG [BAG ...] [--output DIR]

BAG is a bag directory (typically one a killed recorder left without metadata.yaml) or a
bare .mcap file. Everything up to the last complete chunk is kept; see
`demo_recorder.recovery`. Exit code 0 when every bag is readable afterwards, 1 otherwise.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from demo_recorder.bag_reader import BagReadError
from demo_recorder.recovery import recover_bag


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='recover_bag', description=__doc__.split('\n\n')[0])
    parser.add_argument('bags', nargs='+', type=Path, metavar='BAG')
    parser.add_argument('--output', type=Path, default=None,
                        help='write the recovered bag here instead of in place (one BAG only)')
    args = parser.parse_args(argv)
    if args.output is not None and len(args.bags) != 1:
        parser.error('--output takes a single BAG')
    failed = 0
    for bag in args.bags:
        try:
            print(recover_bag(bag, args.output).summary())
        except BagReadError as error:
            print(f'error: {error}', file=sys.stderr)
            failed += 1
    return 1 if failed else 0


if __name__ == '__main__':
    raise SystemExit(main())
