"""Validated loading of the project's YAML configuration files.

Every config error names the file, the dotted key and the problem, so that a user who
mistypes a value sees at once where and what to fix. Readers also refuse keys they do not
know: a typo must not silently fall back to a default.
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from belt_description.paths import share_file


class ConfigError(ValueError):
    """A configuration file is missing, unreadable or holds an invalid value."""

    def __init__(self, path: Path | str, key: str, problem: str) -> None:
        self.path = str(path)
        self.key = key
        self.problem = problem
        super().__init__(f'{self.path}: {key}: {problem}')


def load_yaml(path: Path | str) -> ConfigReader:
    """Read a YAML mapping from `path` and wrap it in a ConfigReader."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(path, '<file>', 'does not exist or is not a regular file')
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as error:
        raise ConfigError(path, '<file>', f'is not valid YAML: {error}') from error
    if not isinstance(data, Mapping):
        raise ConfigError(path, '<file>', 'must hold a mapping at the top level')
    return ConfigReader(path, data)


class ConfigReader:
    """Typed, range-checked access to one mapping of a config file.

    Call `finish()` after reading every key: it rejects keys that were never asked for.
    """

    def __init__(self, path: Path | str, data: Mapping[str, Any], prefix: str = '') -> None:
        self.path = Path(path)
        self._data = data
        self._prefix = prefix
        self._read: set[str] = set()

    def error(self, key: str, problem: str) -> ConfigError:
        return ConfigError(self.path, self._full(key), problem)

    def keys(self) -> list[str]:
        return [str(key) for key in self._data]

    def has(self, key: str) -> bool:
        return key in self._data

    def raw(self, key: str) -> Any:
        if key not in self._data:
            raise self.error(key, 'is missing')
        self._read.add(key)
        return self._data[key]

    def section(self, key: str) -> ConfigReader:
        value = self.raw(key)
        if not isinstance(value, Mapping):
            raise self.error(key, f'must be a mapping, got {type(value).__name__}')
        return ConfigReader(self.path, value, self._full(key) + '.')

    def number(self, key: str, *, minimum: float | None = None, maximum: float | None = None,
               positive: bool = False, default: float | None = None) -> float:
        if default is not None and key not in self._data:
            return float(default)
        return self._check_number(key, self.raw(key), minimum, maximum, positive)

    def integer(self, key: str, *, minimum: int | None = None, maximum: int | None = None,
                default: int | None = None) -> int:
        if default is not None and key not in self._data:
            return default
        value = self.raw(key)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(key, f'must be an integer, got {value!r}')
        self._check_range(key, value, minimum, maximum)
        return value

    def vector(self, key: str, length: int, *, minimum: float | None = None,
               maximum: float | None = None) -> tuple[float, ...]:
        value = self.raw(key)
        if not isinstance(value, Sequence) or isinstance(value, str) or len(value) != length:
            raise self.error(key, f'must be a list of {length} numbers, got {value!r}')
        return tuple(self._check_number(f'{key}[{index}]', item, minimum, maximum, False)
                     for index, item in enumerate(value))

    def vector_list(self, key: str, length: int) -> list[tuple[float, ...]]:
        """A non-empty list of vectors of `length` finite numbers."""
        value = self.raw(key)
        if not isinstance(value, Sequence) or isinstance(value, str) or not value:
            raise self.error(key, f'must be a non-empty list of {length}-vectors, got {value!r}')
        rows = []
        for index, row in enumerate(value):
            if not isinstance(row, Sequence) or isinstance(row, str) or len(row) != length:
                raise self.error(f'{key}[{index}]', f'must be a list of {length} numbers, '
                                 f'got {row!r}')
            rows.append(tuple(self._check_number(f'{key}[{index}][{axis}]', item, None, None,
                                                 False) for axis, item in enumerate(row)))
        return rows

    def string(self, key: str, *, choices: Iterable[str] | None = None,
               default: str | None = None) -> str:
        if default is not None and key not in self._data:
            return default
        value = self.raw(key)
        if not isinstance(value, str) or not value:
            raise self.error(key, f'must be a non-empty string, got {value!r}')
        if choices is not None:
            allowed = list(choices)
            if value not in allowed:
                raise self.error(key, f'unknown value {value!r}; expected one of {allowed}')
        return value

    def string_list(self, key: str) -> list[str]:
        value = self.raw(key)
        if (not isinstance(value, Sequence) or isinstance(value, str)
                or not all(isinstance(item, str) and item for item in value)):
            raise self.error(key, f'must be a list of non-empty strings, got {value!r}')
        return list(value)

    def finish(self) -> None:
        unknown = [str(key) for key in self._data if key not in self._read]
        if unknown:
            raise self.error(unknown[0], 'unknown key (misspelt?); known keys are '
                             f'{sorted(self._read)}')

    def _full(self, key: str) -> str:
        return f'{self._prefix}{key}'

    def _check_number(self, key: str, value: Any, minimum: float | None,
                      maximum: float | None, positive: bool) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(key, f'must be a number, got {value!r}')
        value = float(value)
        if not math.isfinite(value):
            raise self.error(key, f'must be finite, got {value}')
        if positive and value <= 0.0:
            raise self.error(key, f'must be positive, got {value}')
        self._check_range(key, value, minimum, maximum)
        return value

    def _check_range(self, key: str, value: float, minimum: float | None,
                     maximum: float | None) -> None:
        if minimum is not None and value < minimum:
            raise self.error(key, f'must be >= {minimum}, got {value}')
        if maximum is not None and value > maximum:
            raise self.error(key, f'must be <= {maximum}, got {value}')


@dataclass(frozen=True)
class Setting:
    """One node setting: a ROS parameter of a dotted name (`force.upper`), which a ROS 2
    parameter file holds nested (`force: {upper: 35.0}`).

    kind: 'float', 'int', 'bool', 'str', 'float[N]' / 'int[N]' for fixed-size arrays,
    'float[]' / 'str[]' for arrays of any length; numbers (and array elements) must lie in
    [minimum, maximum]; a string must be one of `choices` when they are given, and non-empty
    unless `may_be_empty`.
    """
    kind: str
    minimum: float = -math.inf
    maximum: float = math.inf
    description: str = ''
    read_only: bool = False
    choices: tuple[str, ...] = ()
    may_be_empty: bool = False

    @property
    def is_array(self) -> bool:
        return '[' in self.kind

    @property
    def length(self) -> int | None:
        """The fixed length of an array setting (None: a scalar, or any length)."""
        inside = self.kind[self.kind.index('[') + 1:-1] if self.is_array else ''
        return int(inside) if inside else None

    @property
    def element(self) -> str:
        return self.kind.split('[')[0]


def check_setting(source: Path | str, name: str, setting: Setting, value: Any) -> Any:
    """`value` validated against `setting` (ConfigError naming source and name otherwise)."""
    reader = ConfigReader(source, {name: value})
    if setting.is_array:
        if not isinstance(value, Sequence) or isinstance(value, str):
            raise reader.error(name, f'must be a list, got {value!r}')
        value = list(value)
        if setting.length is not None and len(value) != setting.length:
            raise reader.error(name, f'must be a list of {setting.length} numbers, got {value!r}')
        element = Setting(setting.element, setting.minimum, setting.maximum,
                          choices=setting.choices)
        return [check_setting(source, f'{name}[{index}]', element, item)
                for index, item in enumerate(value)]
    if setting.kind == 'bool':
        if not isinstance(value, bool):
            raise reader.error(name, f'must be true or false, got {value!r}')
        return value
    if setting.kind == 'str':
        if setting.may_be_empty and value == '':
            return value
        return reader.string(name, choices=setting.choices or None)
    if setting.kind == 'int':
        return reader.integer(name, minimum=setting.minimum, maximum=setting.maximum)
    return reader.number(name, minimum=setting.minimum, maximum=setting.maximum)


# The node-name keys of a ROS 2 parameter file that apply to every node.
WILDCARD_NODE_KEYS = ('/**', '**')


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


def read_node_settings(path: Path | str, node_name: str, settings: Mapping[str, Setting]
                       ) -> dict[str, Any]:
    """Every setting of `settings` from the node's parameter file, validated by name.

    The file that defines a node's parameters must give each one, and nothing else: a
    missing default or a misspelt name is a ConfigError naming the file and the parameter.
    """
    given = read_parameter_file(path, node_name)
    for name in given:
        if name not in settings and name != 'use_sim_time':
            raise unknown_parameter(path, name, node_name, settings)
    values = {}
    for name, setting in settings.items():
        if name not in given:
            raise ConfigError(path, name, f'is missing (every parameter of {node_name} '
                              'has its default in this file)')
        values[name] = check_setting(path, name, setting, given[name])
    return values


def parameter_file(package: str, node_name: str) -> Path:
    """The installed parameter file that holds node `node_name`'s defaults."""
    return share_file('config', f'{node_name}.yaml', package=package)


def load_node_settings(package: str, node_name: str, settings: Mapping[str, Setting],
                       overrides: Mapping[str, Any] | None = None,
                       path: Path | str | None = None) -> dict[str, Any]:
    """The node's settings without a node (command-line tools, benchmarks, tests): the
    installed file's values (or `path`'s), with `overrides` by dotted name, validated."""
    path = path or parameter_file(package, node_name)
    values = read_node_settings(path, node_name, settings)
    for name, value in (overrides or {}).items():
        if name not in settings:
            raise unknown_parameter(path, name, node_name, settings)
        values[name] = check_setting(f'override of {node_name}', name, settings[name], value)
    return values


def unknown_parameter(source: Path | str, name: str, node_name: str,
                      declared: Iterable[str]) -> ConfigError:
    """The error for a parameter the node does not have, naming the closest one it has."""
    close = closest_name(name, declared)
    return ConfigError(source, name, f'is not a parameter of {node_name}'
                       + (f' (closest: {close!r})' if close else ''))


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
