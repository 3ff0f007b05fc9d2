"""Console script `bringup`: start the experiment's node graph as separate processes.

The default environment has no `ros2 launch`, so the project ships this bringup; on a
full ROS 2 install `ros2 launch sim_bridge experiment.launch.py` starts the same
executables with the same parameters (both take them from `experiment_config.graph_nodes`).

    bringup [--config experiment.yaml] [--output-dir out/graph] [--nodes sim planner ...]

Each node's output goes to `<output-dir>/logs/<node>.log`; Ctrl-C stops the graph (SIGINT
to every node, as a launch system does) and prints the exit codes. `Graph` is what the
experiment uses to run, watch and restart the same processes.
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
from pathlib import Path

from belt_description.process_graph import NodeProcess
from sim_bridge.experiment_config import NodeSpec, graph_nodes, load_config_for_command


class NodeExited(RuntimeError):
    """A node of the graph is no longer running; names it, its exit code and its log."""


class Graph:
    """The graph's node processes: start, watch, restart, stop."""

    def __init__(self, specs: list[NodeSpec], log_dir: Path) -> None:
        self.specs = {spec.executable: spec for spec in specs}
        self.log_dir = log_dir
        self.processes: dict[str, NodeProcess] = {}

    def start(self, name: str, **parameters: object) -> None:
        """Start node `name` with its configured parameters, `parameters` overriding them."""
        spec = self.specs[name]
        self.log_dir.mkdir(parents=True, exist_ok=True)
        process = NodeProcess(spec.package, spec.executable,
                              {**spec.parameters, **parameters},
                              log_path=self.log_dir / f'{name}.log')
        self.processes[name] = process.start()

    def stop(self, name: str) -> int:
        process = self.processes.pop(name, None)
        return process.stop() if process is not None else 0

    def restart(self, name: str, **parameters: object) -> None:
        self.stop(name)
        self.start(name, **parameters)

    def check(self) -> None:
        """Raise NodeExited if a started node is no longer running."""
        for name, process in self.processes.items():
            if not process.running():
                code = process.process.returncode
                how = (f'was killed by signal {-code}' if code < 0 else f'exited with code {code}')
                raise NodeExited(f'node {name} {how} (log: {process.log_path})')

    def pids(self) -> dict[str, int]:
        return {name: process.process.pid for name, process in self.processes.items()}

    def stop_all(self) -> dict[str, int]:
        """SIGINT to every node, in reverse start order; their exit codes."""
        codes = {}
        for name in reversed(list(self.processes)):
            codes[name] = self.stop(name)
        return codes


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--config', type=Path, help='experiment YAML (default: installed)')
    parser.add_argument('--output-dir', type=Path, default=Path('out/graph'))
    parser.add_argument('--nodes', nargs='+', help='start only these nodes')
    args = parser.parse_args(argv)
    config = load_config_for_command(args.config)
    graph = Graph(graph_nodes(config, args.output_dir), args.output_dir / 'logs')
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
