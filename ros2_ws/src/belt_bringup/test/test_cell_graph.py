"""The cell's graph: launch file and bringup start the same nodes with the same parameter
files, and every parameter those files give is one the node declares, in its range."""

import importlib.util
import sys
import types
from pathlib import Path

import pytest

from belt_bringup.cell_graph import CELL_NODES, cell_nodes, cell_parameter_file
from belt_common.parameter_schema import installed_schemas, read_parameter_file
from belt_description.config import ConfigError
from belt_description.paths import share_file


def _launch_nodes(launch_file: Path, output_dir: Path) -> list[dict]:
    """The Node actions the launch file creates: with launch_ros when it is installed (a full
    ROS install, docker/), else through recording stand-ins for the two launch packages,
    which are not available as wheels here; either way the launch file's own code runs."""
    try:
        from launch import LaunchContext
        from launch.actions import OpaqueFunction
        from launch_ros.actions import Node
        real = True
    except ImportError:
        real = False
    if not real:
        created = []
        stand_ins = {
            'launch': types.SimpleNamespace(LaunchDescription=list),
            'launch.actions': types.SimpleNamespace(
                DeclareLaunchArgument=lambda name, default_value='', **_: (name, default_value),
                OpaqueFunction=lambda function: function),
            'launch.substitutions': types.SimpleNamespace(
                LaunchConfiguration=lambda name: types.SimpleNamespace(
                    perform=lambda context: context[name])),
            'launch_ros.actions': types.SimpleNamespace(
                Node=lambda **kwargs: created.append(kwargs) or kwargs),
        }
        saved = {name: sys.modules.get(name) for name in stand_ins}
        sys.modules.update({name: types.ModuleType(name) for name in stand_ins})
        for name, namespace in stand_ins.items():
            sys.modules[name].__dict__.update(vars(namespace))
    try:
        spec = importlib.util.spec_from_file_location('cell_launch', launch_file)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        description = module.generate_launch_description()
        if real:
            context = LaunchContext()
            context.launch_configurations.update(params_file='', output_dir=str(output_dir))
            opaque = [a for a in description.entities if isinstance(a, OpaqueFunction)][0]
            nodes = [a for a in opaque.execute(context) if isinstance(a, Node)]
            return [{'package': n.node_package, 'executable': n.node_executable,
                     'parameters': n._Node__parameters} for n in nodes]
        arguments = dict(a for a in description if isinstance(a, tuple))
        arguments['output_dir'] = str(output_dir)
        [function] = [a for a in description if callable(a)]
        function(arguments)
        return [{key: kwargs[key] for key in ('package', 'executable', 'parameters')}
                for kwargs in created]
    finally:
        if not real:
            for name, module in saved.items():
                if module is None:
                    sys.modules.pop(name, None)
                else:
                    sys.modules[name] = module


def test_launch_file_starts_what_bringup_starts(tmp_path):
    launched = _launch_nodes(share_file('launch', 'cell.launch.py', package='belt_bringup'),
                             tmp_path)
    brought_up = [{'package': s.package, 'executable': s.executable,
                   'parameters': [*map(str, s.parameter_files), s.parameters]}
                  for s in cell_nodes(tmp_path)]
    assert launched == brought_up
    assert [node['executable'] for node in launched] == list(CELL_NODES)
    # Every node gets the cell's parameter file, and the run's own output directories.
    assert all(node['parameters'][0] == str(cell_parameter_file()) for node in launched)
    by_name = {node['executable']: node['parameters'][-1] for node in launched}
    assert by_name['recorder'] == {'output_dir': str(tmp_path / 'bags')}
    assert by_name['planner'] == {'batch.output_dir': str(tmp_path / 'offline_paths')}


@pytest.mark.parametrize('node', list(CELL_NODES))
def test_every_cell_parameter_is_declared_by_its_node_and_in_range(node):
    given = read_parameter_file(cell_parameter_file(), node)
    schema = installed_schemas()[node]
    for name, value in given.items():
        if name == 'use_sim_time':
            assert value is True  # nodes that keep time in the lockstep
            continue
        assert name in schema.parameters, f'{node}: {name} is not a parameter of the node'
        schema.parameters[name].check(value, cell_parameter_file())
    # The fast lockstep: the sim runs it, and everything that keeps time follows sim time.
    if node == 'sim':
        assert given['time_mode'] == 'fast' and 'use_sim_time' not in given
    if node in ('hybrid_controller', 'simulated_operator', 'recorder'):
        assert given['use_sim_time'] is True
    # The controller and the operator follow the same reference.
    if node in ('hybrid_controller', 'simulated_operator'):
        assert given['topics.reference'] == '/experiment/reference'


def test_a_cell_file_with_a_misspelt_section_is_refused(tmp_path):
    bad = tmp_path / 'cell.yaml'
    bad.write_text('sim:\n  ros__parameter:\n    time_mode: fast\n')
    with pytest.raises(ConfigError, match='sim.ros__parameters: must be a mapping'):
        read_parameter_file(bad, 'sim')
