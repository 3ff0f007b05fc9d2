"""Every node executable exists where `ros2 run` looks, joins the graph and stops on SIGINT."""

import os
import signal
import subprocess
import time
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_prefix, get_packages_with_prefixes
from conftest import wait_until

from belt_common.process_graph import Graph, NodeProcess, NodeSpec

# package -> {executable: ROS node name}
NODE_EXECUTABLES = {
    'sim_bridge': {'sim': 'sim'},
    'belt_planner': {'planner': 'planner'},
    'hybrid_controller': {'hybrid_controller': 'hybrid_controller',
                          'simulated_operator': 'simulated_operator'},
    'demo_recorder': {'recorder': 'recorder'},
    'bc_policy': {'policy_server': 'policy_server'},
}
TOOL_EXECUTABLES = {'sim_bridge': {'pull_experiment'}, 'belt_bringup': {'bringup'},
                    'belt_experiment': {'experiment'},
                    'belt_planner': {'generate_paths', 'identify'},
                    'hybrid_controller': {'teleop'},
                    'demo_recorder': {'player', 'recover_bag', 'export_dataset'},
                    'bc_policy': {'train', 'evaluate'}}
WORKSPACE_INSTALL = Path(__file__).resolve().parents[1] / 'ros2_ws' / 'install'


def test_install_tree_holds_exactly_the_expected_executables():
    for package in set(NODE_EXECUTABLES) | set(TOOL_EXECUTABLES):
        nodes = NODE_EXECUTABLES.get(package, {})
        prefix = Path(get_package_prefix(package))
        assert prefix == WORKSPACE_INSTALL / package
        installed = {path.name for path in (prefix / 'lib' / package).iterdir()
                     if os.access(path, os.X_OK)}
        assert installed == set(nodes) | TOOL_EXECUTABLES.get(package, set())
        # The ament index markers `ros2 run` and `ros2 launch` resolve packages through.
        marker = prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / package
        assert marker.is_file()
        assert (prefix / 'share' / package / 'package.xml').is_file()
    assert set(NODE_EXECUTABLES) | set(TOOL_EXECUTABLES) | {'belt_description', 'belt_common'} \
        <= set(get_packages_with_prefixes())


@pytest.mark.parametrize('package, executable', [
    (package, executable) for package, nodes in NODE_EXECUTABLES.items() for executable in nodes])
def test_node_runs_as_its_own_process_and_exits_cleanly_on_sigint(ros_node, package,
                                                                   executable, tmp_path):
    node_name = NODE_EXECUTABLES[package][executable]
    process = NodeProcess(package, executable, log_path=tmp_path / 'node.log').start()
    try:
        seen = wait_until(lambda: node_name in ros_node.get_node_names(), 20.0, ros_node)
        assert seen, (f'{node_name} never appeared in the graph:\n'
                      + (tmp_path / 'node.log').read_text())
        assert process.running()
        assert process.process.pid != os.getpid()
    finally:
        began = time.monotonic()
        code = process.stop(timeout=5.0)
        elapsed = time.monotonic() - began
    assert code == 0, (tmp_path / 'node.log').read_text()
    assert elapsed < 5.0


def test_a_graph_stops_its_nodes_together_and_kills_one_that_hangs(ros_node, tmp_path):
    graph = Graph([NodeSpec('sim_bridge', 'sim'), NodeSpec('demo_recorder', 'recorder'),
                   NodeSpec('hybrid_controller', 'simulated_operator')], tmp_path)
    for name in ('sim', 'recorder', 'simulated_operator'):
        graph.start(name)
    processes = dict(graph.processes)
    try:
        assert wait_until(lambda: {'sim', 'recorder', 'simulated_operator'} <= set(
            ros_node.get_node_names()), 30.0, ros_node), ros_node.get_node_names()
        # Nodes that hang (stopped: they cannot act on their SIGINT) are killed at the one
        # timeout they share: two waited for one after another would take twice as long.
        # The other exits on its SIGINT, cleanly.
        for name in ('recorder', 'simulated_operator'):
            os.kill(processes[name].process.pid, signal.SIGSTOP)
        began = time.monotonic()
        codes = graph.stop_all(timeout=3.0)
        elapsed = time.monotonic() - began
    finally:
        for process in processes.values():
            if process.running():
                process.process.kill()
    assert codes == {'simulated_operator': -signal.SIGKILL, 'recorder': -signal.SIGKILL,
                     'sim': 0}, codes
    assert 3.0 <= elapsed < 5.5, elapsed
    assert list(codes) == ['simulated_operator', 'recorder', 'sim']  # reverse start order
    assert graph.processes == {} and not any(p.running() for p in processes.values())


def test_a_node_with_a_bad_parameter_exits_with_a_clear_error(tmp_path):
    process = NodeProcess('sim_bridge', 'sim', {'rate_hz': 5.0},
                          log_path=tmp_path / 'node.log').start()
    try:
        process.process.wait(timeout=20)
    except subprocess.TimeoutExpired:
        process.stop()
        pytest.fail('sim kept running with rate_hz out of range')
    log = (tmp_path / 'node.log').read_text()
    assert process.process.returncode == 2
    assert 'rate_hz' in log and 'out of range' in log
    assert 'Traceback' not in log
