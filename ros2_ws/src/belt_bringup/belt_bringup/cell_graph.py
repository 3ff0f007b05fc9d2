"""The simulated cell's node graph: which executables run, with which parameter files.

`bringup`, launch/cell.launch.py and the experiment all start the graph from `cell_nodes`,
so they cannot drift apart. Each node gets its package's defaults (the node reads them
itself), then `config/cell.yaml`, then any further files and the run's own values.
"""

from __future__ import annotations

from pathlib import Path

from belt_common.process_graph import NodeSpec
from belt_description.paths import share_file

# Each node of the cell, by executable name, with the package it lives in.
CELL_NODES = {'sim': 'sim_bridge', 'hybrid_controller': 'hybrid_controller',
              'simulated_operator': 'hybrid_controller', 'recorder': 'demo_recorder',
              'planner': 'belt_planner', 'policy_server': 'bc_policy'}


def cell_parameter_file() -> Path:
    return share_file('config', 'cell.yaml', package='belt_bringup')


def cell_nodes(output_dir: Path, parameter_file: Path | None = None,
               extra_files: dict[str, list[Path]] | None = None) -> list[NodeSpec]:
    """The cell's processes for a run that writes into `output_dir` (bags, offline paths).

    `parameter_file` replaces config/cell.yaml; `extra_files` adds parameter files per node
    after it (the experiment's identified belt model for the planner, say).
    """
    run_parameters = {
        'recorder': {'output_dir': str(output_dir / 'bags')},
        'planner': {'batch.output_dir': str(output_dir / 'offline_paths')},
    }
    files = (parameter_file or cell_parameter_file(),)
    return [NodeSpec(package, executable,
                     files + tuple((extra_files or {}).get(executable, [])),
                     run_parameters.get(executable, {}))
            for executable, package in CELL_NODES.items()]
