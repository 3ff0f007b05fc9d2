"""The simulated cell's node graph: which executables run, with which parameter files.

`bringup`, launch/cell.launch.py and the experiment all start the graph from `cell_nodes`,
so they cannot drift apart. Each node gets its package's defaults (the node reads them
itself), then `config/cell.yaml`, then any further files and the run's own values.
`start_cell` starts the nodes an episode runs on as the experiment's cells do, for a client
(belt_client.cell_client.CellClient) to drive.
"""

from __future__ import annotations

from pathlib import Path

from belt_common.process_graph import Graph, NodeSpec
from belt_description.paths import share_file

# Each node of the cell, by executable name, with the package it lives in.
CELL_NODES = {'sim': 'sim_bridge', 'hybrid_controller': 'hybrid_controller',
              'simulated_operator': 'hybrid_controller', 'recorder': 'demo_recorder',
              'planner': 'belt_planner', 'policy_server': 'bc_policy'}
# The nodes every episode runs on (the planner and the policy server only when asked for).
EPISODE_NODES = ('sim', 'hybrid_controller', 'simulated_operator', 'recorder')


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


def start_cell(graph: Graph, planner: bool = False,
               planner_parameters: dict[str, object] | None = None) -> None:
    """Start the episode nodes of `graph` (a Graph of `cell_nodes`), and the planner with
    `planner_parameters` when `planner`.

    The sim takes no step before the first reset (`hold_until_reset`): every episode begins
    with one, and a lockstep started at once ran for 1-3 s of wall time before it, while
    other cells' nodes were still starting on the same cores. It holds once the controller
    has answered its start state, so its hold (`/sim/held` at 0; a client's
    `wait_until_ready`) says both are up and in lockstep. An idle planner still takes a third
    of a core, hearing every /clock and /joint_states at 500 Hz: started only when asked for.
    """
    graph.start('sim', hold_until_reset=True)
    for name in EPISODE_NODES[1:]:
        graph.start(name)
    if planner:
        graph.start('planner', **(planner_parameters or {}))
