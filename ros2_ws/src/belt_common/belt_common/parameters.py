"""Node parameters, one way in every node of the project.

A node's parameters are its `settings` (name, type, range, description, read-only). Their
defaults are the node's installed ROS 2 parameter file, `share/<package>/config/<node>.yaml`
(`<node>: ros__parameters: ...`); on top of those come the command line's `--params-file`
files and `-p name:=value` overrides, as for any ROS 2 node. Every parameter is declared
with a descriptor. A `-p` override the node does not declare stops it (exit code 2, one line
naming the parameter and the closest declared one): rclpy would drop it silently and the
node would run with the default the user meant to change. An undeclared entry of a
parameter file, which may be shared by several nodes through `/**`, gets one warning.

At run time a change is checked by the on-set callback only (the whole configuration is
built from the current values with the change, and refused with the reason if that fails);
the post-set callback then hands the built configuration to the node.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Generic, TypeVar

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter

from belt_description.config import (
    ConfigError,
    Setting,
    check_setting,
    parameter_file,
    read_node_settings,
    unknown_parameter,
)

Config = TypeVar('Config')
# Declared by rclpy itself on every node.
BUILT_IN_PARAMETERS = ('use_sim_time', 'start_type_description_service')


def descriptor(setting: Setting) -> ParameterDescriptor:
    """The ROS parameter descriptor of a setting: type, range, read-only, description."""
    text = setting.description
    if setting.choices:
        text += f' (one of: {", ".join(setting.choices)})'
    result = ParameterDescriptor(description=text, read_only=setting.read_only)
    if setting.choices:
        result.additional_constraints = f'one of {list(setting.choices)}'
    bounded = math.isfinite(setting.minimum) and math.isfinite(setting.maximum)
    if bounded and setting.element == 'int':
        result.integer_range = [IntegerRange(from_value=int(setting.minimum),
                                             to_value=int(setting.maximum), step=1)]
    elif bounded and setting.element == 'float':
        result.floating_point_range = [FloatingPointRange(from_value=float(setting.minimum),
                                                          to_value=float(setting.maximum))]
    return result


PARAMETER_TYPES = {'float': Parameter.Type.DOUBLE, 'int': Parameter.Type.INTEGER,
                   'bool': Parameter.Type.BOOL, 'str': Parameter.Type.STRING,
                   'float[]': Parameter.Type.DOUBLE_ARRAY,
                   'int[]': Parameter.Type.INTEGER_ARRAY,
                   'str[]': Parameter.Type.STRING_ARRAY}


def _parameter_type(setting: Setting) -> Parameter.Type:
    return PARAMETER_TYPES[f'{setting.element}[]' if setting.is_array else setting.kind]


def command_line_overrides(argv: Sequence[str]) -> list[str]:
    """The parameter names the command line sets with `-p`/`--param` (ROS arguments)."""
    names, in_ros_args, arguments = [], False, list(argv)
    for index, argument in enumerate(arguments):
        if argument == '--ros-args':
            in_ros_args = True
        elif argument == '--':
            in_ros_args = False
        elif in_ros_args and argument in ('-p', '--param') and index + 1 < len(arguments):
            assignment = arguments[index + 1].split(':=', 1)[0]
            names.append(assignment.rsplit(':', 1)[-1])  # `node:name` is for that node only
    return names


class NodeParameters(Generic[Config]):
    """Declares a node's settings as parameters and keeps the configuration built from them.

    The defaults are `share/<package>/config/<name>.yaml`, section `<name>`.
    `build(values)` turns the values by name into the node's configuration, raising
    ConfigError (or ValueError) for a bad one; `apply(config)`, if given, is called after an
    accepted change. `config` is the configuration in force.
    """

    def __init__(self, node: Node, package: str, name: str, settings: Mapping[str, Setting],
                 build: Callable[[dict[str, Any]], Config],
                 apply: Callable[[Config], None] | None = None,
                 argv: Sequence[str] | None = None) -> None:
        # `name` is the node's own name, which names its defaults file and section there;
        # `--ros-args -r __node:=other` renames the node, not its defaults.
        self._node, self.settings, self._build, self._apply = node, settings, build, apply
        self.defaults_file = parameter_file(package, name)
        defaults = read_node_settings(self.defaults_file, name, settings)
        for name, setting in settings.items():
            node.declare_parameter(name, defaults[name] if defaults[name] != [] else
                                   _parameter_type(setting), descriptor(setting))
        self._check_overrides(sys.argv if argv is None else argv)
        self.config: Config = build(self.values())
        self._pending: Config | None = None
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._accept)

    def values(self, changes: Sequence[Parameter] = ()) -> dict[str, Any]:
        """The current values by name (with `changes` applied), each checked by its setting."""
        raw = {name: self._value(name) for name in self.settings}
        raw.update({change.name: change.value for change in changes
                    if change.name in self.settings})
        source = f'parameters of {self._node.get_name()}'
        return {name: check_setting(source, name, setting,
                                    [] if raw[name] is None and setting.is_array else raw[name])
                for name, setting in self.settings.items()}

    def _value(self, name: str) -> Any:
        try:
            return self._node.get_parameter(name).value
        except ParameterUninitializedException:  # an empty array: declared by type alone
            return None

    def _check_overrides(self, argv: Sequence[str]) -> None:
        declared = set(self.settings) | set(BUILT_IN_PARAMETERS)
        node_name = self._node.get_name()
        for name in command_line_overrides(argv):
            if name not in declared:
                raise unknown_parameter('command line', name, node_name, declared)
        for name in sorted(set(self._node._parameter_overrides) - declared):
            self._node.get_logger().warn(
                f'parameter file entry {name!r} is not a parameter of {node_name}; ignored')

    def _validate(self, changes: list[Parameter]) -> SetParametersResult:
        try:
            self._pending = self._build(self.values(changes))
        except (ConfigError, ValueError) as error:
            self._pending = None
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def _accept(self, changes: list[Parameter]) -> None:
        if self._pending is None or not any(change.name in self.settings for change in changes):
            return
        self.config, self._pending = self._pending, None
        if self._apply is not None:
            self._apply(self.config)
