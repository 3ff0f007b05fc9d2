"""The README's node commands work as written: each starts its node with the parameters the
command gives (read back over the node's parameter services), a parameter the node does not
declare stops it with one line and exit code 2, and the reference-topic example makes the
controller follow the policy's trajectory."""

import re
import shlex
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import wait_until
from sensor_msgs.msg import JointState

from belt_common.bags import BagWriter, serialize_cdr
from belt_common.parameter_schema import read_parameter_file
from belt_common.process_graph import NodeProcess
from belt_common.service_calls import get_parameters

ROOT = Path(__file__).resolve().parents[1]
COMMAND = re.compile(r'^(ros2_ws/install/(\w+)/lib/\2/(\w+))(.*?)(?:\s+#.*)?$')
# Executables that are nodes, by the node name they take.
NODES = {'sim': 'sim', 'hybrid_controller': 'hybrid_controller', 'planner': 'planner',
         'recorder': 'recorder', 'player': 'player', 'policy_server': 'policy_server',
         'simulated_operator': 'simulated_operator'}


def readme_node_commands() -> list[tuple[str, str, list[str]]]:
    """(package, executable, arguments) of every node command line of the README's code
    blocks, and the controller's reference-topic example from its text."""
    commands = []
    for line in (ROOT / 'README.md').read_text().splitlines():
        match = COMMAND.match(line.strip())
        if match and match[3] in NODES:
            commands.append((match[2], match[3], shlex.split(match[4])))
    text = ' '.join((ROOT / 'README.md').read_text().split())
    example = re.search(r'`hybrid_controller (--ros-args -p [^`]+)`', text)
    assert example, 'the README no longer shows how to follow the policy trajectory'
    commands.append(('hybrid_controller', 'hybrid_controller', shlex.split(example[1])))
    return commands


def expected_parameters(node_name: str, arguments: list[str]) -> dict[str, object]:
    """The values the command line sets: its `--params-file`s, then `-p name:=value` (YAML,
    as rcl reads it)."""
    expected = {}
    for flag, value in zip(arguments, arguments[1:]):
        if flag == '-p':
            name, text = value.split(':=', 1)
            expected[name] = yaml.safe_load(text)
        elif flag == '--params-file':
            expected.update(read_parameter_file(ROOT / value, node_name))
    return expected


@pytest.fixture(scope='module')
def placeholders(tmp_path_factory) -> dict[str, str]:
    """Real files for the README's placeholder paths: a recorded bag, a policy checkpoint."""
    from test_policy_service import trained_policy
    tmp = tmp_path_factory.mktemp('readme')
    with BagWriter(tmp / 'episode_x') as bag:
        bag.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
        for step in range(50):
            message = JointState(name=['shoulder_pan_joint'], position=[0.01 * step])
            bag.write('/joint_states', (1 + step) * 2_000_000, serialize_cdr(message))
    trained_policy(tmp / 'policy.safetensors')
    return {'demos/episode_x': str(tmp / 'episode_x'), 'demos': str(tmp / 'demos'),
            'policy.safetensors': str(tmp / 'policy.safetensors')}


def substitute(arguments: list[str], placeholders: dict[str, str]) -> list[str]:
    def replace(argument: str) -> str:
        name, sep, value = argument.partition(':=')
        return f'{name}{sep}{placeholders.get(value, value)}' if sep else argument
    return [replace(argument) for argument in arguments]


COMMANDS = readme_node_commands()


def test_the_readme_shows_every_node_with_its_arguments():
    shown = {executable for _, executable, _ in COMMANDS}
    assert {'sim', 'hybrid_controller', 'planner', 'recorder', 'player',
            'policy_server'} <= shown
    assert any('--params-file' in arguments for _, _, arguments in COMMANDS)


@pytest.mark.parametrize('package, executable, arguments', COMMANDS,
                         ids=[f'{e} {" ".join(a)}'[:60] for _, e, a in COMMANDS])
def test_a_readme_command_starts_its_node_with_those_parameters(
        ros_node, tmp_path, placeholders, package, executable, arguments):
    arguments = substitute(arguments, placeholders)
    command = [str(ROOT / 'ros2_ws/install' / package / 'lib' / package / executable),
               *arguments]
    log = tmp_path / 'node.log'
    with open(log, 'w') as output:
        process = subprocess.Popen(command, stdout=output, stderr=subprocess.STDOUT,
                                   start_new_session=True, cwd=ROOT)
    node = NodeProcess(package, executable, log_path=log, process=process)
    try:
        if executable == 'player':  # plays the bag and exits
            assert process.wait(timeout=60) == 0, log.read_text()
            assert 'published 50 messages' in log.read_text()
            return
        assert wait_until(lambda: NODES[executable] in ros_node.get_node_names(), 30.0,
                          ros_node), log.read_text()
        expected = expected_parameters(NODES[executable], arguments)
        if expected:
            got = get_parameters(ros_node, NODES[executable], list(expected))
            for name, value in expected.items():
                if isinstance(value, (int, float, list)) and not isinstance(value, bool):
                    assert list(np.atleast_1d(got[name])) == pytest.approx(
                        list(np.atleast_1d(value))), name
                else:
                    assert got[name] == value, name
        if any('/policy_server/trajectory' in argument for argument in arguments):
            # It follows the policy's trajectory: it subscribes to that topic.
            assert wait_until(lambda: any(
                info.node_name == 'hybrid_controller' for info in
                ros_node.get_subscriptions_info_by_topic('/policy_server/trajectory')),
                10.0, ros_node)
        assert node.running(), log.read_text()
    finally:
        code = node.stop()
    assert code == 0, log.read_text()


@pytest.mark.parametrize('package, executable, wrong, closest', [
    ('hybrid_controller', 'hybrid_controller', 'reference_topic', 'topics.reference'),
    ('belt_planner', 'planner', 'force.uper', 'force.upper'),
    ('sim_bridge', 'sim', 'timemode', 'time_mode'),
])
def test_an_undeclared_override_stops_the_node_with_one_line(tmp_path, package, executable,
                                                             wrong, closest):
    log = tmp_path / 'node.log'
    node = NodeProcess(package, executable, {wrong: 'x'}, log_path=log).start()
    try:
        code = node.process.wait(timeout=60)
    finally:
        node.stop()
    errors = [line for line in log.read_text().splitlines() if line.startswith('error:')]
    assert code == 2
    assert errors == [f'error: command line: {wrong}: is not a parameter of {executable} '
                      f"(closest: '{closest}')"]
    assert 'Traceback' not in log.read_text()


def test_an_undeclared_parameter_file_entry_is_one_warning(ros_node, tmp_path):
    shared = tmp_path / 'shared.yaml'
    shared.write_text('/**:\n  ros__parameters:\n    time_mode: fast\n'
                      'planner:\n  ros__parameters:\n    force:\n      upper: 30.0\n')
    log = tmp_path / 'planner.log'
    node = NodeProcess('belt_planner', 'planner', log_path=log,
                       parameter_files=(shared,)).start()
    try:
        assert wait_until(lambda: 'planner' in ros_node.get_node_names(), 30.0, ros_node)
        assert get_parameters(ros_node, 'planner', ['force.upper']) == {'force.upper': 30.0}
    finally:
        assert node.stop() == 0, log.read_text()
    warnings = [line for line in log.read_text().splitlines() if 'is not a parameter' in line]
    assert len(warnings) == 1 and "'time_mode'" in warnings[0]
