"""Writing rosbag2 bags: the one place the project turns messages into MCAP files.

Every bag the project writes (demonstration episodes from `demo_recorder`, offline path
batches from `belt_planner`) goes through `BagWriter`, a thin layer over rosbags' rosbag2
Writer: storage MCAP (profile `ros2`, `ros2msg` schemas, `cdr` messages, message indexes,
zstd-compressed chunks of about 1 MiB) beside a `metadata.yaml` of version 9, as Jazzy's
`ros2 bag record` writes them. No rclpy here: callers hand in CDR bytes, or generated
message objects through `serialize_cdr`.
"""

from __future__ import annotations

import array
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from rosbags.rosbag2 import (CompressionFormat, CompressionMode, StoragePlugin, Writer,
                             WriterError)
from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness,
                                QosReliability, QosTime)
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore

ROSBAG2_VERSION = 9  # Jazzy

_NO_TIME = QosTime(0, 0)
# What a latched ROS publisher offers (results, plans): reliable, transient local, depth 1.
LATCHED_QOS = Qos(QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE,
                  QosDurability.TRANSIENT_LOCAL, _NO_TIME, _NO_TIME, QosLiveliness.AUTOMATIC,
                  _NO_TIME, False)


def ros_type_name(message: object) -> str:
    """'pkg/msg/Type' of a generated ROS message object (module pkg.msg._type)."""
    package, kind = type(message).__module__.split('.')[:2]
    return f'{package}/{kind}/{type(message).__name__}'


def _to_typestore(value: object, typestore: Typestore) -> object:
    if hasattr(value, 'get_fields_and_field_types'):
        fields = {name: _to_typestore(getattr(value, name), typestore)
                  for name in value.get_fields_and_field_types()}
        return typestore.types[ros_type_name(value)](**fields)
    if isinstance(value, array.array):  # a primitive sequence (float64[] and the like)
        return np.array(value, dtype=np.dtype(value.typecode))
    if isinstance(value, (list, tuple)):
        return [_to_typestore(item, typestore) for item in value]
    return value


def serialize_cdr(message: object, typestore: Typestore | None = None) -> bytes:
    """CDR bytes of a generated ROS message, exactly as they travel on the wire.

    rclpy's `serialize_message` on the Jazzy wheels appends stray bytes after messages
    with nested sequences (JointTrajectory, Path), which strict readers such as rosbags
    reject; serialising through rosbags' typestore gives the exact wire encoding.
    """
    typestore = typestore or get_typestore(Stores.ROS2_JAZZY)
    return bytes(typestore.serialize_cdr(_to_typestore(message, typestore),
                                         ros_type_name(message)))


class BagError(RuntimeError):
    """A bag could not be created or written; the message names the bag and the cause."""


class BagWriter:
    """One rosbag2 bag directory, opened on construction and finished by `close()`.

    Topics are added with `add_topic` (message type as 'pkg/msg/Type', offered QoS as
    rosbags `Qos` profiles, stored in the metadata and the MCAP channels) and written with `write(topic, log_time_ns, cdr_bytes)`. Usable as
    a context manager; leaving the block closes the bag even after an error, so what was
    written stays readable.
    """

    def __init__(self, path: str | Path, *, compress_chunks: bool = True,
                 custom_metadata: dict[str, str] | None = None) -> None:
        self.path = Path(path)
        self._typestore = get_typestore(Stores.ROS2_JAZZY)
        self._connections: dict[str, object] = {}
        self.counts: dict[str, int] = {}
        try:
            self._writer = Writer(self.path, version=ROSBAG2_VERSION,
                                  storage_plugin=StoragePlugin.MCAP)
            if compress_chunks:
                # STORAGE mode compresses inside the storage: zstd MCAP chunks, readable
                # by any MCAP reader, not a compressed file rosbag2 must unpack first.
                self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
            for key, value in (custom_metadata or {}).items():
                self._writer.set_custom_data(str(key), str(value))
            self._writer.open()
        except (OSError, WriterError) as error:
            raise BagError(f'cannot create bag {self.path}: {error}') from error

    def add_topic(self, topic: str, msgtype: str,
                  offered_qos_profiles: Sequence[Qos] = ()) -> None:
        if topic in self._connections:
            raise BagError(f'bag {self.path}: topic {topic} was already added')
        try:
            self._connections[topic] = self._writer.add_connection(
                topic, msgtype, typestore=self._typestore,
                offered_qos_profiles=list(offered_qos_profiles))
        except WriterError as error:
            raise BagError(f'bag {self.path}: cannot add {topic} ({msgtype}): {error}') \
                from error
        self.counts[topic] = 0

    def has_topic(self, topic: str) -> bool:
        return topic in self._connections

    def write(self, topic: str, log_time_ns: int, data: bytes | memoryview) -> None:
        try:
            self._writer.write(self._connections[topic], int(log_time_ns), data)
        except KeyError:
            raise BagError(f'bag {self.path}: topic {topic} was not added') from None
        except OSError as error:
            raise BagError(f'bag {self.path}: write failed: {error}') from error
        self.counts[topic] += 1

    def close(self) -> None:
        """Write the summary, indexes and metadata.yaml; safe to call twice."""
        writer, self._writer = self._writer, None
        if writer is None:
            return
        try:
            writer.close()
        except OSError as error:
            raise BagError(f'bag {self.path}: closing failed: {error}') from error

    @property
    def closed(self) -> bool:
        return self._writer is None

    def __enter__(self) -> 'BagWriter':
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()
