"""Validated loading of the project's YAML configuration files.

Every config error names the file, the dotted key and the problem, so that a user who
mistypes a value sees at once where and what to fix. Readers also refuse keys they do not
know: a typo must not silently fall back to a default.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml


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
