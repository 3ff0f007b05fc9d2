"""Every node declares exactly its schema's parameters, and the generated files are current.

Each node runs as its own process; its parameters and their descriptors are read through
the standard services (`~/list_parameters`, `~/describe_parameters`) and compared with the
node's schema (names, types, read-only, ranges, descriptions). The installed
config/<node>.yaml of every node, and docs/PARAMETERS.md, must be the generator's output
to the byte (`python -m belt_common.parameter_schema --write` remakes them).
"""

import os
import pty
import subprocess
from pathlib import Path

import pytest
from conftest import wait_until
from rcl_interfaces.srv import DescribeParameters, ListParameters
from sensor_msgs.msg import JointState

from belt_common.bags import BagWriter, serialize_cdr
from belt_common.parameter_schema import (
    BUILT_IN_PARAMETERS,
    defaults_file,
    generated_files,
    installed_schemas,
    node_schema,
    source_schemas,
)
from belt_common.parameters import PARAMETER_TYPES
from belt_common.process_graph import NodeProcess, executable_path
from belt_common.service_calls import call_service

ROOT = Path(__file__).resolve().parents[1]
SCHEMAS = installed_schemas()
# What a node needs to stay up long enough to be asked: the player a bag to play (again
# and again), teleop a terminal to read keys from.
START_PARAMETERS = {'sim': {'with_belt': False}, 'player': {'loop': True}}


def test_every_node_with_parameters_has_an_installed_schema():
    assert set(SCHEMAS) == {'sim', 'hybrid_controller', 'simulated_operator', 'teleop',
                            'planner', 'recorder', 'player', 'policy_server'}
    assert {schema.node for schema in source_schemas(ROOT)} == set(SCHEMAS)
    # Test hooks are not parameters.
    assert not [name for schema in SCHEMAS.values() for name in schema.parameters
                if name.startswith('test.')]


@pytest.fixture(scope='module')
def bag(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp('schema') / 'episode'
    with BagWriter(path) as writer:
        writer.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
        for step in range(20):
            message = JointState(name=['shoulder_pan_joint'], position=[0.01 * step])
            writer.write('/joint_states', (1 + step) * 50_000_000, serialize_cdr(message))
    return path


@pytest.fixture
def started(tmp_path, bag):
    """Start a node by name (as its own process); stopped, its terminal closed, after."""
    processes, terminals = [], []

    def start(node: str) -> NodeProcess:
        schema = SCHEMAS[node]
        parameters = dict(START_PARAMETERS.get(node, {}))
        if node == 'player':
            parameters['bag'] = str(bag)
        process = NodeProcess(schema.package, node, parameters, log_path=tmp_path / 'node.log')
        processes.append(process)
        if node != 'teleop':
            return process.start()
        terminal, keys = pty.openpty()  # teleop reads keys from a terminal
        terminals.append(terminal)
        with open(process.log_path, 'w') as log:
            process.process = subprocess.Popen(
                [str(executable_path(schema.package, node))], stdin=keys, stdout=log,
                stderr=subprocess.STDOUT, start_new_session=True)
        os.close(keys)
        return process

    yield start
    for process in processes:
        process.stop()
    for terminal in terminals:
        os.close(terminal)


@pytest.mark.parametrize('node', sorted(SCHEMAS))
def test_a_running_node_declares_its_schema(ros_node, tmp_path, started, node):
    schema = SCHEMAS[node]
    process = started(node)
    assert wait_until(lambda: node in ros_node.get_node_names(), 60.0, ros_node), \
        (tmp_path / 'node.log').read_text()
    listed = call_service(ros_node, ListParameters, f'/{node}/list_parameters',
                          ListParameters.Request(), timeout=10.0, attempts=3)
    names = sorted(set(listed.result.names) - set(BUILT_IN_PARAMETERS))
    assert names == sorted(schema.parameters)
    described = call_service(ros_node, DescribeParameters, f'/{node}/describe_parameters',
                             DescribeParameters.Request(names=names), timeout=10.0,
                             attempts=3).descriptors
    assert process.running(), (tmp_path / 'node.log').read_text()
    assert [descriptor.name for descriptor in described] == names
    for descriptor in described:
        spec = schema.parameters[descriptor.name]
        assert descriptor.type == PARAMETER_TYPES[spec.type].value, spec.name
        assert descriptor.read_only == spec.read_only, spec.name
        assert descriptor.description.startswith(spec.description), spec.name
        ranges = (list(descriptor.floating_point_range) if spec.element == 'double'
                  else list(descriptor.integer_range))
        if spec.bounds is None:
            assert ranges == [], spec.name
        else:
            assert len(ranges) == 1, spec.name
            assert (ranges[0].from_value, ranges[0].to_value) == spec.bounds, spec.name
        if spec.one_of:
            assert descriptor.additional_constraints == f'one of {list(spec.one_of)}'


def test_the_installed_defaults_files_are_generated_from_the_schemas():
    for node, schema in SCHEMAS.items():
        installed = defaults_file(schema.package, node).read_text()
        assert installed == schema.defaults_file_text(), node
        source = ROOT / 'ros2_ws' / 'src' / schema.package / 'config' / f'{node}.yaml'
        assert installed == source.read_text(), f'{node}: rebuild (scripts/setup.sh)'


def test_the_generated_files_of_the_source_tree_are_current():
    stale = [str(path.relative_to(ROOT)) for path, text in generated_files(ROOT).items()
             if not path.is_file() or path.read_text() != text]
    assert stale == [], 'run `python -m belt_common.parameter_schema --write`'


def test_the_installed_schemas_are_the_source_ones():
    for schema in source_schemas(ROOT):
        installed = node_schema(schema.package, schema.node)
        assert installed.parameters == schema.parameters, schema.node
