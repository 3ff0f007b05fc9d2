"""Demonstrations: human-corrected episodes and offline paths, loaded from disk (no rclpy).

Two sources:

1. **demo_recorder's dataset export** (a directory with `index.json` and one `.npz` per
   episode, docs/DEMO_RECORDER.md). Read here without importing demo_recorder; the fields
   relied on are
   - `index.json`: `format` == 'belt_demo_dataset', `version` == 1, `episodes`: a list of
     entries with `file` (the .npz name, relative to the directory);
   - per `.npz`, on one time grid: `t` (N,) s, strictly increasing; `tool_position` (N, 3)
     m and `tool_orientation` (N, 4) x, y, z, w: the gripper_tcp pose in base_link, i.e.
     the corrected path; optionally `offline_position` (N, 3) m (= tool_position -
     correction: the reference the controller tracked). An episode without
     `offline_position` is a demonstration without a known correction;
   - optionally `target_pulley_position` (3,) m: the target pulley's groove centre in
     base_link as measured in the cell while the episode was recorded (where it really
     was; the policies' state is taken relative to it with `data.pulley: measured`).
   Any other array is ignored. A missing or malformed field raises DemonstrationError
   naming the file and the field.

2. **belt_planner batch bags** (rosbag2, docs/BELT_PLANNER.md): every `/offline/path`
   message (nav_msgs/Path, pose i stamped start + t_i) is one offline path, read with
   rosbags' AnyReader. The bags' `/offline/trajectory` and `/offline/forces` are not
   needed here.

Alignment: the dataset already puts the corrected path and its offline reference on the
same time grid, so the pure correction is `tool_position - offline_position` sample by
sample. Paths from different sources are paired by normalised time (`ToolPath.
at_normalised_times`); metrics compare paths by arc length (`metrics.py`).
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bc_policy.tool_path import ToolPath

DATASET_FORMAT = 'belt_demo_dataset'
DATASET_VERSIONS = (1,)
OFFLINE_PATH_TOPIC = '/offline/path'
OFFLINE_PATH_TYPE = 'nav_msgs/msg/Path'


class DemonstrationError(ValueError):
    """A demonstration file cannot be used; the message names the file and the problem."""


@dataclass(frozen=True)
class Demonstration:
    """A path to imitate (`corrected`) and, when known, the offline reference it corrects,
    sampled at the same times, and the target pulley's groove centre (base frame, m) as
    measured while it was recorded."""
    name: str
    corrected: ToolPath
    offline: ToolPath | None = None
    base_p_pulley: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.offline is not None and not np.array_equal(self.offline.times,
                                                           self.corrected.times):
            raise ValueError(f'{self.name}: corrected and offline paths must share their '
                             'time grid')

    @property
    def correction(self) -> np.ndarray:
        """The pure correction (N, 3) m: corrected minus offline position, per sample."""
        if self.offline is None:
            raise ValueError(f'{self.name} has no offline reference, so no correction')
        return self.corrected.base_p_tool - self.offline.base_p_tool


def trim_still_ends(demonstration: Demonstration, radius: float) -> Demonstration:
    """Drop the samples before the tool (or its reference) first moves more than `radius`
    from where it started and after it last was more than `radius` from where it ended:
    an episode records the robot standing still before and after the path, and a still
    start would teach the policy to stay put. One still sample is kept at each end."""
    paths = [demonstration.corrected] + ([demonstration.offline]
                                         if demonstration.offline is not None else [])
    left_start = np.zeros(len(demonstration.corrected), dtype=bool)
    short_of_end = left_start.copy()
    for path in paths:
        p = path.base_p_tool
        left_start |= np.linalg.norm(p - p[0], axis=1) > radius
        short_of_end |= np.linalg.norm(p - p[-1], axis=1) > radius
    if not left_start.any() or not short_of_end.any():
        raise DemonstrationError(f'{demonstration.name}: the tool never moves more than '
                                 f'{radius * 1000:.2f} mm')
    first = max(int(np.argmax(left_start)) - 1, 0)
    last = min(int(np.flatnonzero(short_of_end)[-1]) + 1, len(left_start) - 1)

    def cut(path: ToolPath | None) -> ToolPath | None:
        if path is None:
            return None
        return ToolPath(path.times[first:last + 1], path.base_p_tool[first:last + 1],
                        path.base_q_tool[first:last + 1])

    return Demonstration(demonstration.name, cut(demonstration.corrected),
                         cut(demonstration.offline), demonstration.base_p_pulley)


def _field(arrays, path: Path, name: str, shape_tail: tuple[int, ...], count: int | None):
    if name not in arrays.files:
        raise DemonstrationError(f'{path}: missing field {name!r} (has {sorted(arrays.files)})')
    try:
        value = np.asarray(arrays[name], dtype=float)
    except (ValueError, OSError, zipfile.BadZipFile, EOFError) as error:
        raise DemonstrationError(f'{path}: field {name!r} is unreadable: {error}') from None
    expected = ((count,) if count is not None else (value.shape[0] if value.ndim else -1,)) \
        + shape_tail
    if value.shape != expected:
        raise DemonstrationError(f'{path}: field {name!r} has shape {value.shape}, expected '
                                 f'{expected}')
    if not np.all(np.isfinite(value)):
        raise DemonstrationError(f'{path}: field {name!r} holds NaN or infinite values')
    return value


def load_episode(path: Path | str) -> Demonstration:
    """One exported episode (.npz) as a demonstration; DemonstrationError if unusable."""
    path = Path(path)
    if not path.is_file():
        raise DemonstrationError(f'{path}: episode file does not exist')
    try:
        arrays = np.load(path, allow_pickle=False)
    except (ValueError, OSError, zipfile.BadZipFile, EOFError) as error:
        raise DemonstrationError(f'{path}: not a readable .npz file: {error}') from None
    with arrays:
        times = _field(arrays, path, 't', (), None)
        count = len(times)
        position = _field(arrays, path, 'tool_position', (3,), count)
        orientation = _field(arrays, path, 'tool_orientation', (4,), count)
        offline = (_field(arrays, path, 'offline_position', (3,), count)
                   if 'offline_position' in arrays.files else None)
        pulley = (_field(arrays, path, 'target_pulley_position', (), 3)
                  if 'target_pulley_position' in arrays.files else None)
    try:
        corrected = ToolPath(times, position, orientation)
        # The controller tracked the offline position; its orientation is the tool's.
        reference = ToolPath(times, offline, orientation) if offline is not None else None
    except ValueError as error:
        raise DemonstrationError(f'{path}: {error}') from None
    return Demonstration(path.stem, corrected, reference, pulley)


def load_dataset(directory: Path | str) -> list[Demonstration]:
    """Every episode listed in `directory/index.json`, in the index's order."""
    directory = Path(directory)
    index_path = directory / 'index.json'
    if not index_path.is_file():
        raise DemonstrationError(f'{index_path}: dataset index does not exist (a dataset '
                                 'is the directory demo_recorder\'s export writes)')
    try:
        index = json.loads(index_path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise DemonstrationError(f'{index_path}: not readable JSON: {error}') from None
    if not isinstance(index, dict):
        raise DemonstrationError(f'{index_path}: must hold a JSON object')
    if index.get('format') != DATASET_FORMAT:
        raise DemonstrationError(f'{index_path}: field \'format\' is {index.get("format")!r},'
                                 f' expected {DATASET_FORMAT!r}')
    if index.get('version') not in DATASET_VERSIONS:
        raise DemonstrationError(f'{index_path}: field \'version\' is '
                                 f'{index.get("version")!r}; this reader knows '
                                 f'{list(DATASET_VERSIONS)}')
    episodes = index.get('episodes')
    if not isinstance(episodes, list):
        raise DemonstrationError(f'{index_path}: missing field \'episodes\' (a list)')
    demonstrations = []
    for number, entry in enumerate(episodes):
        if not isinstance(entry, dict) or not isinstance(entry.get('file'), str):
            raise DemonstrationError(f'{index_path}: episodes[{number}] has no field '
                                     '\'file\'')
        demonstrations.append(load_episode(directory / entry['file']))
    if not demonstrations:
        raise DemonstrationError(f'{index_path}: lists no episodes')
    return demonstrations


def read_offline_paths(bag: Path | str) -> list[ToolPath]:
    """Every /offline/path of a belt_planner batch bag, in log-time order."""
    from rosbags.highlevel import AnyReader  # only this function needs the bag reader

    bag = Path(bag)
    if not bag.exists():
        raise DemonstrationError(f'{bag}: bag does not exist')
    paths: list[ToolPath] = []
    try:
        with AnyReader([bag]) as reader:
            connections = [c for c in reader.connections if c.topic == OFFLINE_PATH_TOPIC]
            if not connections:
                raise DemonstrationError(f'{bag}: has no {OFFLINE_PATH_TOPIC} topic (topics: '
                                         f'{sorted({c.topic for c in reader.connections})})')
            for connection in connections:
                if connection.msgtype != OFFLINE_PATH_TYPE:
                    raise DemonstrationError(f'{bag}: {OFFLINE_PATH_TOPIC} has type '
                                             f'{connection.msgtype}, expected '
                                             f'{OFFLINE_PATH_TYPE}')
            for connection, log_time, raw in reader.messages(connections=connections):
                message = reader.deserialize(raw, connection.msgtype)
                paths.append(_path_from_message(message, f'{bag} ({OFFLINE_PATH_TOPIC} at '
                                                         f'log time {log_time})'))
    except DemonstrationError:
        raise
    except Exception as error:  # noqa: BLE001 - rosbags raises many kinds for a bad bag
        raise DemonstrationError(f'{bag}: not a readable bag: {error}') from None
    if not paths:
        raise DemonstrationError(f'{bag}: holds no {OFFLINE_PATH_TOPIC} message')
    return paths


def _path_from_message(message, where: str) -> ToolPath:
    stamps = np.array([p.header.stamp.sec * 1_000_000_000 + p.header.stamp.nanosec
                       for p in message.poses], dtype=np.int64)
    positions = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z]
                          for p in message.poses]).reshape(-1, 3)
    quaternions = np.array([[p.pose.orientation.x, p.pose.orientation.y,
                             p.pose.orientation.z, p.pose.orientation.w]
                            for p in message.poses]).reshape(-1, 4)
    try:
        return ToolPath((stamps - stamps[0]) * 1e-9 if len(stamps) else stamps,
                        positions, quaternions)
    except ValueError as error:
        raise DemonstrationError(f'{where}: {error}') from None
