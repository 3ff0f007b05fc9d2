"""Writing rosbag2 bags: the one place the project turns messages into MCAP files.

Every bag the project writes (demonstration episodes from `demo_recorder`, offline path
batches from `belt_planner`, bags rebuilt by `recover_bag`) goes through `BagWriter`, which
lays a bag out as Jazzy's `ros2 bag record` does with the MCAP storage plugin:

- `<bag>/<bag>_0.mcap`: profile `ros2`; one `ros2msg` schema per message type (the message
  definition with its dependencies, from rosbags' Jazzy type store); one `cdr` channel per
  topic with `offered_qos_profiles` (the YAML string `qos_profiles_yaml` makes) and
  `topic_type_hash` (RIHS01) in its metadata; messages in zstd chunks of about 1 MiB with
  message indexes, chunk indexes, statistics and summary offsets; a `rosbag2` metadata
  record holding the bag's metadata, as `MCAPStorage::update_metadata` writes it.
- `<bag>/metadata.yaml`: `rosbag2_bagfile_information` version 9 with every field Jazzy's
  reader decodes, written atomically when the bag is closed.

The MCAP layer is the `mcap` library's Writer (Foxglove's reference implementation) because
its public `flush()` ends the chunk in progress: `BagWriter.flush` lets a recorder bound
what a crash can lose to the last flush period, and `recover_bag` rebuilds an interrupted
file up to its last complete chunk. Its record packing is the floor of the write path;
`write_many` keeps the rest of the per-message work to a channel lookup, a stamp check and
a count. (rosbags' Writer has no public chunk flush and stores no publish time or type
hash; foxglove-sdk's Rust writer is faster but sets publish time = log time.) No rclpy
here: callers hand in CDR bytes, or generated
message objects through `serialize_cdr`.
"""

from __future__ import annotations

import array
import os
from collections.abc import Iterable, Mapping, Sequence
from operator import index
from pathlib import Path

import numpy as np
import yaml
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter

ROSBAG2_VERSION = 9  # Jazzy
ROS_DISTRO = 'jazzy'
STORAGE_IDENTIFIER = 'mcap'
# rmw's RMW_DURATION_INFINITE as rclpy reports it (Duration.nanoseconds) and rosbag2 writes
# it ({sec: 9223372036, nsec: 854775807}).
INFINITE_DURATION_NS = 2 ** 63 - 1
# What Jazzy's SequentialWriter reports as the start of a bag without messages.
NO_MESSAGES_START_NS = 2 ** 63 - 1
CHUNK_SIZE = 1024 * 1024
MAX_TIME_NS = 2 ** 63 - 1  # rosbag2 stamps are int64 ns; MCAP stores them as uint64


def ros_type_name(message: object) -> str:
    """'pkg/msg/Type' of a generated ROS message object (module pkg.msg._type)."""
    package, kind = type(message).__module__.split('.')[:2]
    return f'{package}/{kind}/{type(message).__name__}'


def _to_typestore(value: object, typestore) -> object:
    if hasattr(value, 'get_fields_and_field_types'):
        fields = {name: _to_typestore(getattr(value, name), typestore)
                  for name in value.get_fields_and_field_types()}
        return typestore.types[ros_type_name(value)](**fields)
    if isinstance(value, array.array):  # a primitive sequence (float64[] and the like)
        return np.array(value, dtype=np.dtype(value.typecode))
    if isinstance(value, (list, tuple)):
        return [_to_typestore(item, typestore) for item in value]
    return value


_jazzy_typestore = None


def serialize_cdr(message: object) -> bytes:
    """CDR bytes of a generated ROS message, exactly as they travel on the wire.

    rclpy's `serialize_message` on the Jazzy wheels appends stray bytes after messages
    with nested sequences (a JointTrajectory of one point: 100 bytes instead of the 88 on
    the wire), which strict readers such as rosbags reject; serialising through rosbags'
    typestore gives the wire encoding.
    """
    global _jazzy_typestore
    if _jazzy_typestore is None:
        from rosbags.typesys import Stores, get_typestore
        _jazzy_typestore = get_typestore(Stores.ROS2_JAZZY)
    return bytes(_jazzy_typestore.serialize_cdr(_to_typestore(message, _jazzy_typestore),
                                                ros_type_name(message)))


class BagError(RuntimeError):
    """A bag could not be created or written; the message names the bag and the cause."""


def _policy_name(value) -> str:
    """rmw's string for a QoS policy: rclpy enums by name (KEEP_LAST -> keep_last)."""
    name = getattr(value, 'name', None)
    if name is None:
        raise BagError(f'not a QoS policy value: {value!r}')
    return name.lower()


def _duration_lines(key: str, duration) -> list[str]:
    nanoseconds = int(getattr(duration, 'nanoseconds', duration))
    return [f'  {key}:', f'    sec: {nanoseconds // 1_000_000_000}',
            f'    nsec: {nanoseconds % 1_000_000_000}']


def qos_profiles_yaml(profiles: Iterable) -> str:
    """The `offered_qos_profiles` string Jazzy's rosbag2 writes for these publisher profiles.

    `profiles` are rclpy `QoSProfile`s (as `Node.get_publishers_info_by_topic` reports them:
    history `unknown` and depth 0, since DDS does not propagate history) or anything with the
    same attributes. The text is what `rosbag2_storage::serialize_rclcpp_qos_vector` emits
    for metadata version 9 (yaml-cpp block style, keys in rmw_qos_profile_t order, policy
    names as rmw's strings, durations as sec/nsec, no trailing newline); '' for no profiles.
    """
    lines: list[str] = []
    for profile in profiles:
        lines += [f'- history: {_policy_name(profile.history)}',
                  f'  depth: {int(profile.depth)}',
                  f'  reliability: {_policy_name(profile.reliability)}',
                  f'  durability: {_policy_name(profile.durability)}',
                  *_duration_lines('deadline', profile.deadline),
                  *_duration_lines('lifespan', profile.lifespan),
                  f'  liveliness: {_policy_name(profile.liveliness)}',
                  *_duration_lines('liveliness_lease_duration',
                                   profile.liveliness_lease_duration),
                  '  avoid_ros_namespace_conventions: '
                  f'{"true" if profile.avoid_ros_namespace_conventions else "false"}']
    return '\n'.join(lines)


QOS_PROFILE_KEYS = ('history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan',
                    'liveliness', 'liveliness_lease_duration',
                    'avoid_ros_namespace_conventions')


def parse_qos_profiles(text: str) -> list[dict]:
    """The profiles of an `offered_qos_profiles` string (v9: names; v8 and older: numbers).

    Raises ValueError naming what is missing, so a reader can say which topic is affected.
    """
    if not text or not text.strip():
        return []
    try:
        profiles = yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise ValueError(f'offered_qos_profiles is not YAML: {error}') from None
    if not isinstance(profiles, list) or not all(isinstance(p, dict) for p in profiles):
        raise ValueError('offered_qos_profiles is not a list of profiles')
    for profile in profiles:
        missing = [key for key in QOS_PROFILE_KEYS if key not in profile]
        if missing:
            raise ValueError(f'offered_qos_profiles lacks {missing}')
    return profiles


def bag_metadata(*, mcap_name: str, topics: list[dict], start_ns: int, end_ns: int,
                 custom_data: Mapping[str, str] | None = None) -> dict:
    """`rosbag2_bagfile_information` of a one-file MCAP bag, in the key order Jazzy writes.

    `topics` holds per topic: name, type, offered_qos_profiles (the YAML string),
    type_description_hash, message_count. Times are log times in ns; a bag without messages
    starts at INT64_MAX with duration 0, as Jazzy reports it.
    """
    message_count = sum(int(topic['message_count']) for topic in topics)
    if message_count == 0:
        start_ns, end_ns = NO_MESSAGES_START_NS, NO_MESSAGES_START_NS
    duration = {'nanoseconds': int(end_ns - start_ns)}
    starting_time = {'nanoseconds_since_epoch': int(start_ns)}
    return {
        'version': ROSBAG2_VERSION,
        'storage_identifier': STORAGE_IDENTIFIER,
        'duration': duration,
        'starting_time': starting_time,
        'message_count': message_count,
        'topics_with_message_count': [{
            'topic_metadata': {
                'name': topic['name'],
                'type': topic['type'],
                'serialization_format': 'cdr',
                # v9 stores the profiles as YAML structure here, as a string in the MCAP.
                'offered_qos_profiles': parse_qos_profiles(topic['offered_qos_profiles']),
                'type_description_hash': topic['type_description_hash'],
            },
            'message_count': int(topic['message_count']),
        } for topic in topics],
        'compression_format': '',  # chunk compression lives inside the MCAP storage
        'compression_mode': '',
        'relative_file_paths': [mcap_name],
        'files': [{'path': mcap_name, 'starting_time': dict(starting_time),
                   'duration': dict(duration), 'message_count': message_count}],
        'custom_data': dict(custom_data) if custom_data else None,
        'ros_distro': ROS_DISTRO,
    }


def dump_bag_metadata(information: dict) -> str:
    return yaml.safe_dump(information, sort_keys=False, default_flow_style=False, width=4096)


def write_metadata_yaml(bag_dir: Path, information: dict) -> Path:
    """Write `<bag_dir>/metadata.yaml` atomically (a crash never leaves half a file)."""
    path = Path(bag_dir) / 'metadata.yaml'
    temporary = path.with_suffix('.yaml.tmp')
    temporary.write_text(dump_bag_metadata({'rosbag2_bagfile_information': information}))
    temporary.replace(path)
    return path


def mcap_file_name(bag_dir: str | Path) -> str:
    """Jazzy names the first (here: only) storage file of bag `x` `x_0.mcap`."""
    return f'{Path(bag_dir).name}_0.mcap'


class BagWriter:
    """One rosbag2 bag directory, created on construction and finished by `close()`.

    Topics are added with `add_topic` (message type as 'pkg/msg/Type', offered QoS as the
    `qos_profiles_yaml` string) and written with `write(topic, log_time_ns, cdr_bytes)`, or
    many at once with `write_many` (what a recorder's writer thread uses).
    `flush()` ends the chunk in progress and hands the file to the OS, so everything written
    before it survives the process being killed. Usable as a context manager; leaving the
    block closes the bag even after an error, so what was written stays readable. Not thread
    safe: callers that write from several threads hold one lock around it.
    """

    def __init__(self, path: str | Path, *, compress_chunks: bool = True,
                 custom_metadata: Mapping[str, str] | None = None) -> None:
        self.path = Path(path)
        self.mcap_path = self.path / mcap_file_name(self.path)
        self.counts: dict[str, int] = {}
        self.custom_data: dict[str, str] = {str(k): str(v)
                                            for k, v in (custom_metadata or {}).items()}
        self._topics: dict[str, dict] = {}
        self._channel_ids: dict[str, int] = {}
        self._schema_ids: dict[str, int] = {}
        self._start_ns: int | None = None
        self._end_ns: int | None = None
        self._typestore = None
        try:
            self.path.mkdir(parents=True, exist_ok=False)
            self._stream = open(self.mcap_path, 'xb')
        except OSError as error:
            raise BagError(f'cannot create bag {self.path}: {error}') from error
        self._mcap: McapWriter | None = McapWriter(
            self._stream, chunk_size=CHUNK_SIZE,
            compression=CompressionType.ZSTD if compress_chunks else CompressionType.NONE)
        self._guarded('start', lambda: self._mcap.start(profile='ros2',
                                                        library='belt_common.bags'))

    def _guarded(self, what: str, action):
        if self._mcap is None:
            raise BagError(f'bag {self.path} is closed')
        try:
            return action()
        except OSError as error:
            raise BagError(f'bag {self.path}: {what} failed: {error}') from error

    def _definition(self, msgtype: str) -> tuple[str, str]:
        """Message definition (ros2msg with dependencies) and RIHS01 hash of a Jazzy type."""
        if self._typestore is None:
            from rosbags.typesys import Stores, get_typestore
            self._typestore = get_typestore(Stores.ROS2_JAZZY)
        from rosbags.typesys import TypesysError
        try:
            msgdef, _ = self._typestore.generate_msgdef(msgtype, ros_version=2)
            return msgdef, self._typestore.hash_rihs01(msgtype)
        except TypesysError as error:
            raise BagError(f'bag {self.path}: unknown message type {msgtype}: {error}') \
                from None

    def add_topic(self, topic: str, msgtype: str, offered_qos_profiles: str = '', *,
                  msgdef: str | None = None, type_hash: str | None = None) -> None:
        """Add a channel; `msgdef`/`type_hash` default to the Jazzy definition of `msgtype`
        (pass them to copy a channel whose type this machine does not know, as recovery does).
        """
        if topic in self._topics:
            raise BagError(f'bag {self.path}: topic {topic} was already added')
        try:
            parse_qos_profiles(offered_qos_profiles)
        except ValueError as error:
            raise BagError(f'bag {self.path}: topic {topic}: {error}') from None
        if msgdef is None or type_hash is None:
            known_msgdef, known_hash = self._definition(msgtype)
            msgdef = known_msgdef if msgdef is None else msgdef
            type_hash = known_hash if type_hash is None else type_hash
        if msgtype not in self._schema_ids:
            self._schema_ids[msgtype] = self._guarded('adding a schema', lambda: (
                self._mcap.register_schema(msgtype, 'ros2msg', msgdef.encode())))
        self._channel_ids[topic] = self._guarded('adding a channel', lambda: (
            self._mcap.register_channel(topic, 'cdr', self._schema_ids[msgtype], {
                'offered_qos_profiles': offered_qos_profiles, 'topic_type_hash': type_hash})))
        self._topics[topic] = {'name': topic, 'type': msgtype,
                               'offered_qos_profiles': offered_qos_profiles,
                               'type_description_hash': type_hash}
        self.counts[topic] = 0

    def has_topic(self, topic: str) -> bool:
        return topic in self._topics

    def write(self, topic: str, log_time_ns: int, data: bytes | memoryview,
              publish_time_ns: int | None = None) -> None:
        """Write one message; `publish_time_ns` (the sender's stamp) defaults to the log time."""
        self.write_many(((topic, log_time_ns, data,
                          log_time_ns if publish_time_ns is None else publish_time_ns),))

    def write_many(self, messages: Sequence[tuple[str, int, bytes | memoryview, int]]) -> None:
        """Write `(topic, log_time_ns, data, publish_time_ns)` messages in order.

        The hot path of every recorder: the bag's bookkeeping (counts, first and last log
        time) is done once per call, so per message only the mcap library's record packing
        is left. A message on a topic that was not added stops the call before it is written;
        the ones before it are written and counted.
        """
        if self._mcap is None:
            raise BagError(f'bag {self.path} is closed')
        add_message, channel_ids, counts = self._mcap.add_message, self._channel_ids, self.counts
        written = 0
        try:
            for topic, log_time_ns, data, publish_time_ns in messages:
                try:
                    channel = channel_ids[topic]
                    # Checked before the record is started: a bad stamp half-way through
                    # packing would leave a broken record in the chunk.
                    if not (0 <= index(log_time_ns) <= MAX_TIME_NS
                            and 0 <= index(publish_time_ns) <= MAX_TIME_NS):
                        raise ValueError
                except KeyError:
                    raise BagError(f'bag {self.path}: topic {topic} was not added') from None
                except (TypeError, ValueError):
                    raise BagError(f'bag {self.path}: {topic}: log time {log_time_ns!r} or '
                                   f'publish time {publish_time_ns!r} is not an integer '
                                   f'number of ns in [0, 2^63)') from None
                add_message(channel, log_time_ns,
                            data if isinstance(data, bytes) else bytes(data), publish_time_ns)
                counts[topic] += 1
                written += 1
        except OSError as error:
            raise BagError(f'bag {self.path}: writing failed: {error}') from error
        finally:
            if written:
                log_times = [message[1] for message in messages[:written]]
                first, last = min(log_times), max(log_times)
                if self._start_ns is None or first < self._start_ns:
                    self._start_ns = first
                if self._end_ns is None or last > self._end_ns:
                    self._end_ns = last

    def set_custom_data(self, key: str, value: str) -> None:
        """A `custom_data` entry of metadata.yaml (and of the `rosbag2` MCAP record)."""
        self.custom_data[str(key)] = str(value)

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """An MCAP metadata record, written (and flushed) now, so it survives a crash."""
        record = {str(k): str(v) for k, v in data.items()}
        self._guarded('adding metadata', lambda: self._mcap.add_metadata(name, record))
        self.flush()

    def flush(self, sync: bool = False) -> None:
        """End the chunk in progress and hand the file to the OS (`sync`: also to the disk)."""
        def action():
            self._mcap.flush()
            if sync:
                os.fsync(self._stream.fileno())
        self._guarded('flushing', action)

    def metadata(self) -> dict:
        """What metadata.yaml will say about the messages written so far."""
        return bag_metadata(mcap_name=self.mcap_path.name, topics=[
            {**topic, 'message_count': self.counts[name]} for name, topic in self._topics.items()],
            start_ns=self._start_ns or 0, end_ns=self._end_ns or 0,
            custom_data=self.custom_data)

    def close(self) -> None:
        """Write the summary, indexes and metadata.yaml; safe to call twice.

        If the MCAP cannot be finished (disk full), the file still holds every chunk flushed
        before; the error says so, and `recover_bag` rebuilds the bag from it.
        """
        if self._mcap is None:
            return
        information = self.metadata()
        try:
            self._mcap.add_metadata('rosbag2', {
                'serialized_metadata': dump_bag_metadata(information)})
            self._mcap.finish()
            self._stream.close()
            write_metadata_yaml(self.path, information)
        except OSError as error:
            raise BagError(f'bag {self.path}: closing failed ({error}); the complete chunks '
                           f'written so far stay in {self.mcap_path}: rebuild the bag with '
                           f'`recover_bag {self.path}`') from error
        finally:
            self._mcap = None
            if not self._stream.closed:
                try:
                    self._stream.close()
                except OSError:
                    pass

    @property
    def closed(self) -> bool:
        return self._mcap is None

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()
