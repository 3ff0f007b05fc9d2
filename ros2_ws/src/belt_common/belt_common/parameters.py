"""Node parameters on a node: declared from the node's schema (belt_common.parameter_schema).

A node's parameters, with their types, ranges, descriptions and defaults, are its schema
`share/<package>/parameters/<node>.yaml`; on top of the defaults come the command line's
`--params-file` files and `-p name:=value` overrides, as for any ROS 2 node. Every parameter
is declared with a descriptor. A `-p` override the node does not declare stops it (exit code
2, one line naming the parameter and the closest declared one): rclpy would drop it silently
and the node would run with the default the user meant to change. An undeclared entry of a
parameter file, which may be shared by several nodes through `/**`, gets one warning.

At run time a change is checked by the on-set callback only (the values with the change are
validated by the schema and built into the node's configuration, and refused with the
reason if that fails); the post-set callback then hands the built configuration to the node.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter

from belt_common.parameter_schema import (
    BUILT_IN_PARAMETERS,
    NodeSchema,
    ParameterSpec,
    Params,
    defaults_file,
    node_schema,
)
from belt_common.rclpy_internals import parameter_overrides
from belt_description.config import ConfigError

PARAMETER_TYPES = {'double': Parameter.Type.DOUBLE, 'int': Parameter.Type.INTEGER,
                   'bool': Parameter.Type.BOOL, 'string': Parameter.Type.STRING,
                   'double_array': Parameter.Type.DOUBLE_ARRAY,
                   'int_array': Parameter.Type.INTEGER_ARRAY,
                   'string_array': Parameter.Type.STRING_ARRAY}


def descriptor(spec: ParameterSpec) -> ParameterDescriptor:
    """The ROS parameter descriptor of a parameter: type, range, read-only, description."""
    text = spec.description
    if spec.one_of:
        text += f' (one of: {", ".join(map(str, spec.one_of))})'
    result = ParameterDescriptor(description=text, read_only=spec.read_only,
                                 type=PARAMETER_TYPES[spec.type].value)
    if spec.one_of:
        result.additional_constraints = f'one of {list(spec.one_of)}'
    if spec.bounds is not None and spec.element == 'int':
        result.integer_range = [IntegerRange(from_value=int(spec.bounds[0]),
                                             to_value=int(spec.bounds[1]), step=1)]
    elif spec.bounds is not None and spec.element == 'double':
        result.floating_point_range = [FloatingPointRange(from_value=float(spec.bounds[0]),
                                                          to_value=float(spec.bounds[1]))]
    return result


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


class NodeParameters:
    """Declares a node's parameters from its schema and keeps their values in force.

    `check(params)`, if given, raises ConfigError (or ValueError) for a combination of
    values that each pass the schema but do not fit together (its return value is not
    used); `apply(params)`, if given, is called after an accepted change. `config` is the
    validated `Params` in force.
    """

    def __init__(self, node: Node, package: str, name: str,
                 check: Callable[[Params], object] | None = None,
                 apply: Callable[[Params], None] | None = None,
                 argv: Sequence[str] | None = None) -> None:
        # `name` is the node's own name, which names its schema and defaults file;
        # `--ros-args -r __node:=other` renames the node, not its parameters.
        self._node, self._apply = node, apply
        self._check: Callable[[Params], object] = check or (lambda params: None)
        self.schema: NodeSchema = node_schema(package, name)
        self.defaults_file = defaults_file(package, name)
        for parameter, spec in self.schema.parameters.items():
            default = list(spec.default) if spec.is_array else spec.default
            node.declare_parameter(parameter, default if default != [] else
                                   PARAMETER_TYPES[spec.type], descriptor(spec))
        self._check_overrides(sys.argv if argv is None else argv)
        self.config: Params = self.values()
        self._check(self.config)
        self._pending: Params | None = None
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._accept)

    def values(self, changes: Sequence[Parameter] = ()) -> Params:
        """The current values (with `changes` applied), validated by the schema."""
        raw = {name: self._value(name) for name in self.schema.parameters}
        raw.update({change.name: change.value for change in changes
                    if change.name in self.schema.parameters})
        return self.schema.params(
            {name: [] if raw[name] is None and spec.is_array else raw[name]
             for name, spec in self.schema.parameters.items()},
            f'parameters of {self._node.get_name()}')

    def _value(self, name: str) -> Any:
        try:
            return self._node.get_parameter(name).value
        except ParameterUninitializedException:  # an empty array: declared by type alone
            return None

    def _check_overrides(self, argv: Sequence[str]) -> None:
        declared = set(self.schema.parameters) | set(BUILT_IN_PARAMETERS)
        node_name = self._node.get_name()
        for name in command_line_overrides(argv):
            if name not in declared:
                raise self.schema.unknown(name, 'command line')
        for name in sorted(set(parameter_overrides(self._node)) - declared):
            self._node.get_logger().warn(
                f'parameter file entry {name!r} is not a parameter of {node_name}; ignored')

    def _validate(self, changes: list[Parameter]) -> SetParametersResult:
        try:
            params = self.values(changes)
            self._check(params)
            self._pending = params
        except (ConfigError, ValueError) as error:
            self._pending = None
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def _accept(self, changes: list[Parameter]) -> None:
        if self._pending is None or not any(change.name in self.schema.parameters
                                            for change in changes):
            return
        self.config, self._pending = self._pending, None
        if self._apply is not None:
            self._apply(self.config)
