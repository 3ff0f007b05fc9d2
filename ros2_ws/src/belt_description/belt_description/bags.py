"""Writing rosbag2 bags: the one place the project turns messages into MCAP files.

Every bag the project writes (demonstration episodes from `demo_recorder`, offline path
batches from `belt_planner`) goes through `BagWriter`, a thin layer over rosbags' rosbag2
Writer: storage MCAP (profile `ros2`, `ros2msg` schemas, `cdr` messages, message indexes,
zstd-compressed chunks of about 1 MiB) beside a `metadata.yaml` of version 9, as Jazzy's
`ros2 bag record` writes them. No rclpy here: callers hand in CDR bytes.
"""

from __future__ import annotations

from pathlib import Path

from rosbags.rosbag2 import (CompressionFormat, CompressionMode, StoragePlugin, Writer,
                             WriterError)
from rosbags.typesys import Stores, get_typestore

ROSBAG2_VERSION = 9  # Jazzy


class BagError(RuntimeError):
    """A bag could not be created or written; the message names the bag and the cause."""


class BagWriter:
    """One rosbag2 bag directory, opened on construction and finished by `close()`.

    Topics are added with `add_topic` (message type as 'pkg/msg/Type', offered QoS as the
    rosbag2 YAML string) and written with `write(topic, log_time_ns, cdr_bytes)`. Usable as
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

    def add_topic(self, topic: str, msgtype: str, offered_qos_profiles: str = '') -> None:
        if topic in self._connections:
            raise BagError(f'bag {self.path}: topic {topic} was already added')
        try:
            self._connections[topic] = self._writer.add_connection(
                topic, msgtype, typestore=self._typestore,
                offered_qos_profiles=offered_qos_profiles)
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
