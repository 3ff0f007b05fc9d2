"""Episode bags to time-aligned numpy arrays: what bc_policy trains from (pure: no rclpy).

One `.npz` per episode plus `index.json` (format in docs/DEMO_RECORDER.md). The
resampling rule, explicitly:

1. Each stream's sample time is its message's `header.stamp` (the producer's clock: sim
   time in simulation), or the bag's log time when a topic's stamps are all zero. Samples
   are sorted by time; of samples with equal times the last one is kept.
2. The grid is `t0 + k / rate_hz` for k = 0 .. N-1, spanning the overlap of every stream the
   episode has (latest first sample to earliest last sample): no extrapolation, no NaN.
3. Vectors (positions, corrections, wrenches, joint positions) are linearly interpolated
   per component; orientations are slerped (shortest arc, scipy `Slerp`).
4. `offline_position` = `tool_position - correction` on the grid: the reference the
   controller was tracking, i.e. the offline path in time with the corrected one.
   `planned_path_*` is the geometry of the episode's last `/planner/path` and
   `target_pulley_position` the position of its last `/sim/target_pulley` (the target
   pulley as measured in the cell; not resampled).

All positions are in the robot base frame (`base_link`), metres; wrenches N and N m.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from rosbags.typesys import Stores, get_typestore
from scipy.spatial.transform import Rotation, Slerp

from demo_recorder.bag_reader import Bag, BagReadError, read_bag

FORMAT = 'belt_demo_dataset'
FORMAT_VERSION = 1
DEFAULT_RATE_HZ = 100.0
TOOL_POSE_TOPIC = '/hybrid_controller/tool_pose'
# stream name -> (topic, message type); tool_pose is required, the others optional.
STREAMS = {
    'tool_pose': (TOOL_POSE_TOPIC, 'geometry_msgs/msg/PoseStamped'),
    'correction': ('/hybrid_controller/correction', 'geometry_msgs/msg/Vector3Stamped'),
    'wrench': ('/force_torque_sensor_broadcaster/wrench', 'geometry_msgs/msg/WrenchStamped'),
    'human_wrench': ('/human/wrench', 'geometry_msgs/msg/WrenchStamped'),
    'joint_states': ('/joint_states', 'sensor_msgs/msg/JointState'),
}
PLANNED_PATH = ('/planner/path', 'nav_msgs/msg/Path')
TARGET_PULLEY = ('/sim/target_pulley', 'geometry_msgs/msg/PoseStamped')

_typestore = get_typestore(Stores.ROS2_JAZZY)


class DatasetError(ValueError):
    """An episode cannot be exported; the message names the bag and the reason."""


@dataclass
class Stream:
    """Samples of one topic: times (int64 ns since the epoch) and values (n, k)."""
    times_ns: np.ndarray
    values: np.ndarray
    time_source: str  # 'header.stamp' or 'log_time'
    names: list[str] = field(default_factory=list)  # joint names for joint_states

    @property
    def max_gap(self) -> float:
        return float(np.max(np.diff(self.times_ns))) * 1e-9 if len(self.times_ns) > 1 else 0.0

    def seconds_after(self, origin_ns: int) -> np.ndarray:
        # Relative first: float64 seconds since the epoch would only resolve ~0.2 us.
        return (self.times_ns - origin_ns) * 1e-9


def _stamp(header) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def _values(name: str, message, joint_names: list[str]) -> list[float]:
    if name == 'tool_pose':
        p, q = message.pose.position, message.pose.orientation
        return [p.x, p.y, p.z, q.x, q.y, q.z, q.w]
    if name == 'correction':
        v = message.vector
        return [v.x, v.y, v.z]
    if name in ('wrench', 'human_wrench'):
        f, t = message.wrench.force, message.wrench.torque
        return [f.x, f.y, f.z, t.x, t.y, t.z]
    # joint_states: in the order of the first message's names
    by_name = dict(zip(message.name, message.position))
    return [by_name.get(joint, np.nan) for joint in joint_names]


def read_stream(bag: Bag, name: str) -> Stream | None:
    """Decode one stream of the bag; None if the bag has no message on its topic."""
    topic, expected_type = STREAMS[name]
    info = bag.topics.get(topic)
    messages = [m for m in bag.messages if m.topic == topic]
    if info is None or not messages:
        return None
    if info.msgtype != expected_type:
        raise DatasetError(f'bag {bag.mcap_path}: topic {topic} has type {info.msgtype}, '
                           f'expected {expected_type}')
    stamps, log_times, rows, joint_names = [], [], [], []
    for message in messages:
        try:
            decoded = _typestore.deserialize_cdr(message.data, expected_type)
        except Exception as error:  # noqa: BLE001 - corrupt CDR raises anything
            raise DatasetError(f'bag {bag.mcap_path}: a {topic} message at log time '
                               f'{message.log_time_ns} does not decode as {expected_type}: '
                               f'{error}') from None
        if name == 'joint_states' and not joint_names:
            joint_names = list(decoded.name)
        stamps.append(_stamp(decoded.header))
        log_times.append(message.log_time_ns)
        rows.append(_values(name, decoded, joint_names))
    use_stamps = any(stamps)
    times = np.array(stamps if use_stamps else log_times, dtype=np.int64)
    values = np.array(rows, dtype=float)
    # Sort by time; of equal times keep the last sample (np.unique keeps the first, so
    # look at the reversed arrays).
    order = np.argsort(times, kind='stable')
    times, values = times[order], values[order]
    _, last = np.unique(times[::-1], return_index=True)
    keep = len(times) - 1 - last
    return Stream(times[keep], values[keep],
                  'header.stamp' if use_stamps else 'log_time', joint_names)


def _interpolate(times: np.ndarray, values: np.ndarray, grid: np.ndarray) -> np.ndarray:
    return np.column_stack([np.interp(grid, times, column) for column in values.T])


def _slerp(times: np.ndarray, quaternions_xyzw: np.ndarray, grid: np.ndarray) -> np.ndarray:
    if len(times) == 1:
        return np.repeat(quaternions_xyzw[:1], len(grid), axis=0)
    return Slerp(times, Rotation.from_quat(quaternions_xyzw))(grid).as_quat()


def last_message(bag: Bag, topic: str, expected_type: str):
    """The bag's last message on `topic`, decoded; None if it has none."""
    messages = [m for m in bag.messages if m.topic == topic]
    if not messages:
        return None
    if bag.topics[topic].msgtype != expected_type:
        raise DatasetError(f'bag {bag.mcap_path}: topic {topic} has type '
                           f'{bag.topics[topic].msgtype}, expected {expected_type}')
    try:
        return _typestore.deserialize_cdr(messages[-1].data, expected_type)
    except Exception as error:  # noqa: BLE001 - corrupt CDR raises anything
        raise DatasetError(f'bag {bag.mcap_path}: the last {topic} message does not decode '
                           f'as {expected_type}: {error}') from None


def target_pulley_position(bag: Bag) -> np.ndarray | None:
    """(3,) m, base frame: the target pulley's position of the last /sim/target_pulley."""
    message = last_message(bag, *TARGET_PULLEY)
    if message is None:
        return None
    p = message.pose.position
    position = np.array([p.x, p.y, p.z])
    if not np.all(np.isfinite(position)):
        raise DatasetError(f'bag {bag.mcap_path}: {TARGET_PULLEY[0]} holds NaN or infinite '
                           'values')
    return position


def planned_path(bag: Bag) -> tuple[np.ndarray, np.ndarray] | None:
    """(positions (M,3), orientations xyzw (M,4)) of the last /planner/path, if any."""
    path = last_message(bag, *PLANNED_PATH)
    if path is None:
        return None
    positions = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z]
                          for p in path.poses]).reshape(-1, 3)
    orientations = np.array([[p.pose.orientation.x, p.pose.orientation.y,
                              p.pose.orientation.z, p.pose.orientation.w]
                             for p in path.poses]).reshape(-1, 4)
    return positions, orientations


def episode_arrays(bag: Bag, rate_hz: float = DEFAULT_RATE_HZ) -> tuple[dict, dict]:
    """(arrays for the .npz, index entry) of one episode; DatasetError if not exportable."""
    if not rate_hz > 0:
        raise DatasetError(f'rate must be > 0 Hz (got {rate_hz})')
    streams = {name: stream for name in STREAMS
               if (stream := read_stream(bag, name)) is not None}
    if 'tool_pose' not in streams:
        raise DatasetError(f'bag {bag.mcap_path} has no {TOOL_POSE_TOPIC} messages: no '
                           'corrected path to export')
    start_ns = max(int(stream.times_ns[0]) for stream in streams.values())
    end = min(int(stream.times_ns[-1]) for stream in streams.values()) - start_ns
    end *= 1e-9  # s after the grid's start
    count = int(np.floor(end * rate_hz + 1e-9)) + 1 if end >= 0 else 0
    if count < 2:
        raise DatasetError(f'bag {bag.mcap_path}: its streams {sorted(streams)} overlap for '
                           f'{max(end, 0.0):.4f} s, less than two samples at '
                           f'{rate_hz} Hz')
    grid = np.arange(count) / rate_hz  # s after start_ns
    times = {name: stream.seconds_after(start_ns) for name, stream in streams.items()}
    tool = streams['tool_pose'].values
    arrays = {'t': grid, 't0_ns': np.int64(start_ns),
              'tool_position': _interpolate(times['tool_pose'], tool[:, :3], grid),
              'tool_orientation': _slerp(times['tool_pose'], tool[:, 3:], grid)}
    if 'correction' in streams:
        arrays['correction'] = _interpolate(times['correction'],
                                            streams['correction'].values, grid)
        arrays['offline_position'] = arrays['tool_position'] - arrays['correction']
    for name, key in (('wrench', 'wrench'), ('human_wrench', 'human_wrench'),
                      ('joint_states', 'joint_positions')):
        if name in streams:
            arrays[key] = _interpolate(times[name], streams[name].values, grid)
    path = planned_path(bag)
    if path is not None:
        arrays['planned_path_position'], arrays['planned_path_orientation'] = path
    pulley = target_pulley_position(bag)
    if pulley is not None:
        arrays['target_pulley_position'] = pulley
    entry = {
        'samples': count, 'rate_hz': rate_hz, 'duration_s': float(grid[-1] - grid[0]),
        't0_ns': start_ns, 'arrays': sorted(arrays),
        'streams': {name: {'topic': STREAMS[name][0], 'samples': len(stream.times_ns),
                           'time_source': stream.time_source,
                           'max_gap_s': stream.max_gap} for name, stream in streams.items()},
        'joint_names': streams['joint_states'].names if 'joint_states' in streams else [],
        'custom_data': bag.custom_data(),
    }
    return arrays, entry


def export_dataset(bags: list[Path], output: Path,
                   rate_hz: float = DEFAULT_RATE_HZ) -> dict:
    """Write one .npz per exportable episode and `index.json`; returns the index.

    A bag that cannot be read or exported is listed under `skipped` with the reason (which
    names the file and, for a damaged bag, what `recover_bag` can salvage); the others are
    still exported.
    """
    output = Path(output)
    output.mkdir(parents=True, exist_ok=True)
    index = {'format': FORMAT, 'version': FORMAT_VERSION, 'rate_hz': rate_hz,
             'episodes': [], 'skipped': []}
    names: set[str] = set()
    for bag_path in bags:
        try:
            bag = read_bag(bag_path)
            arrays, entry = episode_arrays(bag, rate_hz)
        except (BagReadError, DatasetError) as error:
            index['skipped'].append({'bag': str(bag_path), 'reason': str(error)})
            continue
        name = Path(bag_path).name.removesuffix('.mcap')
        while name in names:
            name += '_'
        names.add(name)
        np.savez(output / f'{name}.npz', **arrays)
        index['episodes'].append({'file': f'{name}.npz', 'bag': str(bag_path), **entry})
    (output / 'index.json').write_text(json.dumps(index, indent=2))
    return index


def load_episode(path: str | Path) -> dict[str, np.ndarray]:
    """The arrays of one exported episode (what bc_policy reads)."""
    with np.load(path) as data:
        return {key: data[key] for key in data.files}
