"""Console script `bringup`: start the simulated cell's node graph as separate processes.

The default environment has no `ros2 launch`, so the project ships this bringup; on a
full ROS 2 install `ros2 launch belt_bringup cell.launch.py` starts the same executables
with the same parameter files (both take them from `belt_bringup.cell_graph.cell_nodes`).

    bringup [--params-file cell.yaml] [--output-dir out/graph] [--nodes sim planner ...]

Each node's output goes to `<output-dir>/logs/<node>.log`; Ctrl-C stops the graph (SIGINT
to every node, as a launch system does) and prints the exit codes.
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
from pathlib import Path

from belt_bringup.cell_graph import cell_nodes
from belt_common.process_graph import Graph, NodeExited


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--params-file', type=Path,
                        help='the cell\'s parameter file (default: the installed cell.yaml)')
    parser.add_argument('--output-dir', type=Path, default=Path('out/graph'))
    parser.add_argument('--nodes', nargs='+', help='start only these nodes')
    args = parser.parse_args(argv)
    if args.params_file is not None and not args.params_file.is_file():
        print(f'error: {args.params_file}: no such file', file=sys.stderr)
        return 2
    graph = Graph(cell_nodes(args.output_dir, args.params_file), args.output_dir / 'logs')
    names = args.nodes or list(graph.specs)
    unknown = sorted(set(names) - set(graph.specs))
    if unknown:
        print(f'error: unknown nodes {unknown}; the graph has {list(graph.specs)}',
              file=sys.stderr)
        return 2
    stopping = False

    def on_signal(signum, frame) -> None:
        nonlocal stopping
        stopping = True

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    code = 0
    try:
        for name in names:
            graph.start(name)
        print(f'[bringup] started {names}; logs in {graph.log_dir}; Ctrl-C stops', flush=True)
        while not stopping:
            graph.check()
            time.sleep(0.2)
    except NodeExited as error:
        print(f'[bringup] {error}', file=sys.stderr)
        code = 1
    finally:
        codes = graph.stop_all()
        print(f'[bringup] stopped: exit codes {codes}', flush=True)
    return code


if __name__ == '__main__':
    raise SystemExit(main())
