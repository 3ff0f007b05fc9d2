"""Node parameters declared once: one schema file per node, everything else made from it.

A node's schema is `ros2_ws/src/<package>/parameters/<node>.yaml`, installed to
`share/<package>/parameters/`, in generate_parameter_library's layout: the node name, then
the parameters nested by their dotted names (`admittance: mass: ...` is `admittance.mass`),
each leaf holding `type` (double, int, bool, string, double_array, int_array,
string_array), `default_value`, `description`, optionally `read_only` and `validation`
(`bounds<>: [lo, hi]` of a number, `element_bounds<>: [lo, hi]` of each array element,
`one_of<>: [[...]]`, `fixed_size<>: [n]`, `not_empty<>: []`). The elements of a
string_array are non-empty names (topics) in every schema of the project.

From a schema come (no rclpy here; belt_common.parameters declares them on a node):
- `Params`, the validated values as a nested frozen object whose attribute paths are the
  parameter names (`params.admittance.mass`);
- the node's defaults file `config/<node>.yaml`, a standard `<node>: ros__parameters:` file
  for `--params-file` (`defaults_file_text`);
- the reference docs/PARAMETERS.md (`reference_text`).

`python -m belt_common.parameter_schema --write` regenerates the defaults files and the
reference from the source schemas; `--check` says which are stale (exit 1).
"""

from __future__ import annotations

import argparse
import difflib
import functools
import os
import re
import sys
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from ament_index_python.packages import get_packages_with_prefixes

from belt_description.config import ConfigError, ConfigReader, load_yaml
from belt_description.paths import share_file

TYPES = ('double', 'int', 'bool', 'string', 'double_array', 'int_array', 'string_array')
VALIDATIONS = ('bounds<>', 'element_bounds<>', 'one_of<>', 'fixed_size<>', 'not_empty<>')
LEAF_KEYS = ('type', 'default_value', 'description', 'read_only', 'validation')
# The node-name keys of a ROS 2 parameter file that apply to every node.
WILDCARD_NODE_KEYS = ('/**', '**')
# Declared by rclpy itself on every node; a parameter file may set it for any node.
BUILT_IN_PARAMETERS = ('use_sim_time', 'start_type_description_service')
GENERATOR = 'python -m belt_common.parameter_schema --write'
SCHEMA_DIR, DEFAULTS_DIR = 'parameters', 'config'
REFERENCE = Path('docs', 'PARAMETERS.md')
LINE_LENGTH = 100  # of a generated defaults file


@dataclass(frozen=True)
class ParameterSpec:
    """One parameter of a node's schema."""
    name: str                      # dotted: `admittance.mass`
    type: str                      # one of TYPES
    default: Any
    description: str
    read_only: bool = False
    bounds: tuple[float, float] | None = None  # of a number, or of each array element
    one_of: tuple[Any, ...] = ()
    fixed_size: int | None = None
    not_empty: bool = False

    @property
    def is_array(self) -> bool:
        return self.type.endswith('_array')

    @property
    def element(self) -> str:
        return self.type.removesuffix('_array')

    def check(self, value: Any, source: Path | str) -> Any:
        """`value` validated and normalised (numbers as float or int, arrays as tuples);
        ConfigError naming `source` and the parameter otherwise."""
        if not self.is_array:
            return self._check_element(self.name, value, source)
        reader = ConfigReader(source, {})
        if not isinstance(value, Sequence) or isinstance(value, str):
            raise reader.error(self.name, f'must be a list, got {value!r}')
        if self.fixed_size is not None and len(value) != self.fixed_size:
            raise reader.error(self.name, f'must be a list of {self.fixed_size} values, '
                               f'got {list(value)!r}')
        if self.not_empty and not value:
            raise reader.error(self.name, 'must not be empty')
        return tuple(self._check_element(f'{self.name}[{index}]', item, source)
                     for index, item in enumerate(value))

    def _check_element(self, name: str, value: Any, source: Path | str) -> Any:
        reader = ConfigReader(source, {name: value})
        lower, upper = self.bounds or (None, None)
        if self.element == 'bool':
            if not isinstance(value, bool):
                raise reader.error(name, f'must be true or false, got {value!r}')
            return value
        if self.element == 'string':
            if value == '' and not (self.not_empty or self.is_array or self.one_of):
                return value
            return reader.string(name, choices=self.one_of or None)
        if self.element == 'int':
            return reader.integer(name, minimum=lower, maximum=upper)
        return reader.number(name, minimum=lower, maximum=upper)


class Params:
    """A node's validated parameter values, frozen, as nested attributes by dotted name:
    `params.admittance.mass` is parameter `admittance.mass` (arrays are tuples)."""

    def __init__(self, schema: NodeSchema, values: Mapping[str, Any], prefix: str = '') -> None:
        object.__setattr__(self, '_schema', schema)
        object.__setattr__(self, '_prefix', prefix)
        object.__setattr__(self, '_values', dict(values))
        groups: dict[str, None] = {}
        for name, value in values.items():
            if not name.startswith(prefix):
                continue
            head, _, rest = name[len(prefix):].partition('.')
            if rest:
                groups[head] = None
            else:
                object.__setattr__(self, head, value)
        for head in groups:
            object.__setattr__(self, head, Params(schema, values, f'{prefix}{head}.'))

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f'parameters are frozen: use replace() to change {name!r}')

    def __eq__(self, other: object) -> bool:
        return (isinstance(other, Params) and self._schema.node == other._schema.node
                and self.flat() == other.flat())

    __hash__ = None  # type: ignore[assignment]  # equal by value, and not immutable deep down

    def __repr__(self) -> str:
        return f'Params({self._schema.node}: {self.flat()!r})'

    def flat(self) -> dict[str, Any]:
        """The values of this group by their names below it (`mass` of `admittance`)."""
        return {name[len(self._prefix):]: value for name, value in self._values.items()
                if name.startswith(self._prefix)}

    def replace(self, changes: Mapping[str, Any]) -> Params:
        """The whole node's parameters with `changes` (by full dotted name), each checked
        against its schema (a node's cross-parameter checks are its own: run them too)."""
        return self._schema.params({**self._values, **changes}, 'replace()')


@dataclass(frozen=True)
class NodeSchema:
    """The parameters of node `node` of `package`, read from the schema file `path`."""
    package: str
    node: str
    path: Path
    parameters: dict[str, ParameterSpec]

    def params(self, values: Mapping[str, Any] | None = None,
               source: Path | str | None = None) -> Params:
        """The defaults with `values` (by dotted name) on top, each validated."""
        source = source or f'parameters of {self.node}'
        for name in values or {}:
            if name not in self.parameters:
                raise self.unknown(name, source)
        merged = {**self.defaults(), **(values or {})}
        return Params(self, {name: spec.check(merged[name], source)
                             for name, spec in self.parameters.items()})

    def defaults(self) -> dict[str, Any]:
        return {name: spec.default for name, spec in self.parameters.items()}

    def unknown(self, name: str, source: Path | str,
                also: Iterable[str] = BUILT_IN_PARAMETERS) -> ConfigError:
        """The error for a parameter the node does not have, naming its closest one."""
        close = closest_name(name, [*self.parameters, *also])
        return ConfigError(source, name, f'is not a parameter of {self.node}'
                           + (f' (closest: {close!r})' if close else ''))

    def defaults_file_text(self) -> str:
        """config/<node>.yaml: the defaults as a standard ROS 2 parameter file."""
        lines = [f'# Generated from {self.source_name}',
                 f'# by `{GENERATOR}`: do not edit.',
                 f'# The defaults of node `{self.node}`, for `--ros-args --params-file FILE`;',
                 '# every parameter\'s type, range and description: docs/PARAMETERS.md.',
                 f'{self.node}:', '  ros__parameters:']
        written: list[str] = []
        for name, spec in self.parameters.items():
            *groups, leaf = name.split('.')
            for depth, group in enumerate(groups):
                if written[:depth + 1] != groups[:depth + 1]:
                    lines.append('    ' + '  ' * depth + f'{group}:')
            written = groups
            indent = '    ' + '  ' * len(groups)
            value = _yaml_value(spec.default)
            if spec.is_array and len(indent + leaf + value) > LINE_LENGTH - 2:
                # One element a line: a long flow list past the line's end is hard to read.
                lines.append(f'{indent}{leaf}:')
                lines += [f'{indent}  - {_yaml_value(item)}' for item in spec.default]
            else:
                lines.append(f'{indent}{leaf}: {value}')
        return '\n'.join(lines) + '\n'

    @property
    def source_name(self) -> str:
        return f'ros2_ws/src/{self.package}/{SCHEMA_DIR}/{self.node}.yaml'


def _yaml_value(value: Any) -> str:
    if isinstance(value, tuple):
        value = list(value)
    return yaml.safe_dump(value, default_flow_style=True, width=10_000).removesuffix(
        '\n...\n').strip()


def load_schema(path: Path | str, package: str) -> NodeSchema:
    """The schema in `path` (its one top-level key is the node's name)."""
    reader = load_yaml(path)
    if len(reader.keys()) != 1:
        raise reader.error('<file>', f'must hold one node, got {reader.keys()}')
    node = reader.keys()[0]
    parameters: dict[str, ParameterSpec] = {}
    _read_group(reader.section(node), '', parameters)
    return NodeSchema(package, node, Path(path), parameters)


def _read_group(reader: ConfigReader, prefix: str, into: dict[str, ParameterSpec]) -> None:
    for key in reader.keys():
        if key.startswith('_') or hasattr(Params, key):
            raise reader.error(key, 'a parameter name must not start with _ nor be one of '
                               'flat, replace')
        section = reader.section(key)
        if section.has('type'):
            into[prefix + key] = _read_leaf(section, prefix + key)
        else:
            _read_group(section, f'{prefix}{key}.', into)


# Each validation's arguments, as generate_parameter_library writes them: a list of
# (number of arguments, what each must be).
VALIDATION_ARGUMENTS = {'bounds<>': (2, 'number'), 'element_bounds<>': (2, 'number'),
                        'one_of<>': (1, 'list'), 'fixed_size<>': (1, 'integer'),
                        'not_empty<>': (0, '')}


def _validation_arguments(validation: ConfigReader, key: str) -> list:
    """The arguments of validation `key`, checked for their count and kind."""
    count, kind = VALIDATION_ARGUMENTS[key]
    arguments = validation.raw(key)
    kinds = {'number': lambda a: isinstance(a, (int, float)) and not isinstance(a, bool),
             'integer': lambda a: isinstance(a, int) and not isinstance(a, bool),
             'list': lambda a: isinstance(a, list), '': lambda a: True}
    if (not isinstance(arguments, list) or len(arguments) != count
            or not all(kinds[kind](argument) for argument in arguments)):
        expected = f'[{", ".join([kind] * count)}]' if count else '[]'
        raise validation.error(key, f'arguments must be {expected}, got {arguments!r}')
    return arguments


def _read_leaf(reader: ConfigReader, name: str) -> ParameterSpec:
    kind = reader.string('type', choices=TYPES)
    description = reader.string('description')
    read_only = reader.raw('read_only') if reader.has('read_only') else False
    if not isinstance(read_only, bool):
        raise reader.error('read_only', f'must be true or false, got {read_only!r}')
    checks: dict[str, Any] = {}
    if reader.has('validation'):
        validation = reader.section('validation')
        for key in validation.keys():
            if key not in VALIDATIONS:
                raise validation.error(key, f'unknown validation; known: {list(VALIDATIONS)}')
            checks[key] = _validation_arguments(validation, key)
        validation.finish()
    bounds = checks.get('bounds<>', checks.get('element_bounds<>'))
    one_of = checks.get('one_of<>', [[]])[0]
    spec = ParameterSpec(
        name=name, type=kind, default=None, description=description, read_only=read_only,
        bounds=tuple(bounds) if bounds is not None else None, one_of=tuple(one_of),
        fixed_size=checks['fixed_size<>'][0] if 'fixed_size<>' in checks else None,
        not_empty='not_empty<>' in checks)
    try:
        default = spec.check(reader.raw('default_value'), reader.path)
    except ConfigError as error:  # named by the schema's key, not the parameter's
        raise reader.error('default_value', error.problem) from None
    reader.finish()
    return ParameterSpec(**{**spec.__dict__, 'default': default})


@functools.cache
def node_schema(package: str, node: str) -> NodeSchema:
    """The installed schema of node `node` (share/<package>/parameters/<node>.yaml)."""
    return load_schema(share_file(SCHEMA_DIR, f'{node}.yaml', package=package), package)


def installed_schemas() -> dict[str, NodeSchema]:
    """Every node schema installed by this workspace (share/<package>/parameters/*.yaml of
    the packages whose prefix is the workspace's install tree), by node name."""
    schemas: dict[str, NodeSchema] = {}
    workspace = Path(share_file(package='belt_common')).parents[2]
    for package, prefix in sorted(get_packages_with_prefixes().items()):
        if Path(prefix).parent != workspace:
            continue
        for path in sorted(share_file(SCHEMA_DIR, package=package).glob('*.yaml')):
            if path.stem in schemas:
                raise ConfigError(path, '<file>', f'node {path.stem!r} has a schema in '
                                  f'{schemas[path.stem].package} too')
            schemas[path.stem] = node_schema(package, path.stem)
    return schemas


def defaults_file(package: str, node: str) -> Path:
    """The installed defaults file of node `node` (share/<package>/config/<node>.yaml)."""
    return share_file(DEFAULTS_DIR, f'{node}.yaml', package=package)


def read_parameter_file(path: Path | str, node_name: str) -> dict[str, Any]:
    """The parameters a ROS 2 parameter file gives node `node_name`, by dotted name.

    The file's layout is the standard one (`node_name: ros__parameters: {...}`, also under
    `/node_name` or the wildcard `/**`); nested mappings are dotted names, as rcl reads them.
    The node's own section overrides the wildcard's.
    """
    reader = load_yaml(path)
    values: dict[str, Any] = {}
    for key in (*WILDCARD_NODE_KEYS, node_name, f'/{node_name}'):
        if not reader.has(key):
            continue
        section = reader.section(key)
        parameters = section.raw('ros__parameters') if section.has('ros__parameters') else None
        if not isinstance(parameters, Mapping):
            raise section.error('ros__parameters', 'must be a mapping of parameters')
        _flatten(reader, key + '.ros__parameters.', parameters, '', values)
    return values


def _flatten(reader: ConfigReader, where: str, data: Mapping[str, Any], prefix: str,
             into: dict[str, Any]) -> None:
    for key, value in data.items():
        if not isinstance(key, str):
            raise reader.error(f'{where}{prefix}{key}', 'parameter names must be strings')
        if isinstance(value, Mapping):
            _flatten(reader, where, value, f'{prefix}{key}.', into)
        else:
            into[f'{prefix}{key}'] = value


def load_params(package: str, node: str, overrides: Mapping[str, Any] | None = None,
                path: Path | str | None = None) -> Params:
    """A node's parameters without a node (command-line tools, benchmarks, tests): the
    schema's defaults, then parameter file `path`'s entries for the node (if given), then
    `overrides` by dotted name; an unknown name is a ConfigError naming the closest."""
    schema = node_schema(package, node)
    values: dict[str, Any] = {}
    if path is not None:
        values = {name: value for name, value in read_parameter_file(path, node).items()
                  if name not in BUILT_IN_PARAMETERS}
    params = schema.params(values, path)
    if overrides:
        params = schema.params({**params.flat(), **overrides}, f'overrides of {node}')
    return params


def closest_name(name: str, names: Iterable[str]) -> str | None:
    """The name of `names` most like `name` (for 'did you mean'), if any is alike at all.

    Compared as written and as sorted words, so that a name with its words in another order
    or grouping (`reference_topic` for `topics.reference`) still finds its match.
    """
    def words(text: str) -> str:
        return ' '.join(sorted(re.split(r'[._]', text.lower())))

    def likeness(candidate: str) -> float:
        return max(difflib.SequenceMatcher(None, name.lower(), candidate.lower()).ratio(),
                   difflib.SequenceMatcher(None, words(name), words(candidate)).ratio())

    best = max(names, key=likeness, default=None)
    return best if best is not None and likeness(best) >= 0.5 else None


def _range_text(spec: ParameterSpec) -> str:
    parts = []
    if spec.bounds is not None:
        parts.append(f'{_yaml_value(spec.bounds[0])} to {_yaml_value(spec.bounds[1])}'
                     + (' each' if spec.is_array else ''))
    if spec.one_of:
        parts.append('one of ' + ', '.join(f'`{choice}`' for choice in spec.one_of))
    if spec.fixed_size is not None:
        parts.append(f'{spec.fixed_size} values')
    if spec.not_empty:
        parts.append('not empty')
    return '; '.join(parts)


def reference_text(schemas: Iterable[NodeSchema]) -> str:
    """docs/PARAMETERS.md: every node's parameters, one table a node."""
    lines = ['# Node parameters', '',
             f'Generated from the nodes\' parameter schemas by `{GENERATOR}`: do not edit. '
             'Each node declares exactly these parameters (type, range, read-only, '
             'description as below); its defaults are the generated '
             '`ros2_ws/src/<package>/config/<node>.yaml`, and `--ros-args --params-file '
             'FILE` or `-p name:=value` override them. A read-only parameter is set at '
             'start only.', '']
    for schema in schemas:
        lines += [f'## `{schema.node}` ({schema.package})', '',
                  f'Schema: `{schema.source_name}`; defaults: '
                  f'`ros2_ws/src/{schema.package}/{DEFAULTS_DIR}/{schema.node}.yaml`.', '',
                  '| name | type | default | range | read-only | description |',
                  '| --- | --- | --- | --- | --- | --- |']
        for name, spec in schema.parameters.items():
            cells = [f'`{name}`', spec.type, f'`{_yaml_value(spec.default)}`',
                     _range_text(spec), 'yes' if spec.read_only else 'no', spec.description]
            lines.append('| ' + ' | '.join(cell.replace('|', '\\|') for cell in cells) + ' |')
        lines.append('')
    return '\n'.join(lines)


def source_schemas(root: Path) -> list[NodeSchema]:
    """Every node schema of the source tree under `root`, by package then node."""
    paths = sorted((root / 'ros2_ws' / 'src').glob(f'*/{SCHEMA_DIR}/*.yaml'))
    return [load_schema(path, path.parent.parent.name) for path in paths]


def generated_files(root: Path) -> dict[Path, str]:
    """Every generated file under `root` with the text it must hold."""
    schemas = source_schemas(root)
    files = {root / 'ros2_ws' / 'src' / schema.package / DEFAULTS_DIR / f'{schema.node}.yaml':
             schema.defaults_file_text() for schema in schemas}
    files[root / REFERENCE] = reference_text(schemas)
    return files


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    action = parser.add_mutually_exclusive_group(required=True)
    action.add_argument('--write', action='store_true', help='regenerate the files')
    action.add_argument('--check', action='store_true', help='exit 1 if any is stale')
    parser.add_argument('--root', type=Path, default=Path(os.environ.get('BELT_ROOT', '.')),
                        help='repository root (default: $BELT_ROOT or .)')
    args = parser.parse_args(argv)
    stale = []
    for path, text in generated_files(args.root).items():
        if path.is_file() and path.read_text() == text:
            continue
        if args.write:
            path.write_text(text)
            print(f'wrote {path}')
        else:
            stale.append(path)
    for path in stale:
        print(f'stale: {path} (run `{GENERATOR}`)', file=sys.stderr)
    return 1 if stale else 0


if __name__ == '__main__':
    sys.exit(main())
