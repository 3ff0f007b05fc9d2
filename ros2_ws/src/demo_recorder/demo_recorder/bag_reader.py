"""Reading rosbag2 MCAP bags, including damaged ones (pure: no rclpy).

One scan reads every record of the MCAP file in file order, chunk by chunk, and keeps
going past what it can: a chunk whose CRC or compression is broken is skipped (later
chunks still count), and the scan stops at the first record it cannot frame (a file cut
short by a crash ends in the middle of a chunk). The result says exactly what was read
and what was lost, so the player, the dataset export and `recover_bag` share one notion
of "readable" and name the file and the salvageable part in their errors.

A bag is a rosbag2 directory (`metadata.yaml` + MCAP), or a bare `.mcap` file, or a
directory whose `metadata.yaml` is missing (then its one `.mcap` file is read).
"""

from __future__ import annotations

import io
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import yaml
from mcap.records import Channel, Chunk, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk


class BagReadError(RuntimeError):
    """A bag cannot be read as asked; the message names the file and what is salvageable."""


class BagMessage(NamedTuple):
    topic: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes


@dataclass(frozen=True)
class BagTopic:
    name: str
    msgtype: str
    offered_qos_profiles: str
    type_hash: str
    schema_encoding: str
    schema_text: str
    message_count: int


@dataclass
class Bag:
    """What one scan of a bag's MCAP file found; `messages` are in log-time order."""

    path: Path
    mcap_path: Path
    topics: dict[str, BagTopic]
    messages: list[BagMessage]
    metadata_records: list[tuple[str, dict[str, str]]]
    file_size: int
    complete_chunks: int
    # Bytes from the start of the file that hold whole records (the salvageable prefix).
    readable_bytes: int
    footer_found: bool
    problems: list[str] = field(default_factory=list)  # damage: data was lost
    notes: list[str] = field(default_factory=list)  # no loss (e.g. metadata.yaml missing)
    metadata_yaml: dict | None = None

    @property
    def damaged(self) -> bool:
        return bool(self.problems)

    @property
    def message_count(self) -> int:
        return len(self.messages)

    @property
    def start_ns(self) -> int:
        return self.messages[0].log_time_ns if self.messages else 0

    @property
    def end_ns(self) -> int:
        return self.messages[-1].log_time_ns if self.messages else 0

    def custom_data(self) -> dict[str, str]:
        """Episode metadata: metadata.yaml's custom_data, else the MCAP metadata records'
        (`rosbag2` custom_data, then `episode*` records, later ones overriding earlier)."""
        if self.metadata_yaml is not None:
            data = self.metadata_yaml.get('custom_data') or {}
            if data:
                return {str(k): str(v) for k, v in data.items()}
        merged: dict[str, str] = {}
        for name, record in self.metadata_records:
            if name == 'rosbag2' and 'serialized_metadata' in record:
                try:
                    merged.update((yaml.safe_load(record['serialized_metadata'])
                                   or {}).get('custom_data') or {})
                except yaml.YAMLError:
                    pass
            elif name.startswith('episode'):
                merged.update(record)
        return merged

    def salvage(self) -> str:
        """One sentence on what can be read from this bag."""
        topics = {name: topic.message_count for name, topic in self.topics.items()}
        return (f'{self.message_count} messages ({topics}) in {self.complete_chunks} complete '
                f'chunks, the first {self.readable_bytes} of {self.file_size} bytes')

    def describe_damage(self) -> str:
        return (f'bag {self.mcap_path} is damaged: {"; ".join(self.problems)}. Salvageable: '
                f'{self.salvage()}; rebuild a readable bag with `recover_bag {self.path}`')


def _decoded(data: bytes) -> str:
    return data.decode('utf-8', errors='replace')


def scan_mcap(mcap_path: Path, bag_path: Path | None = None) -> Bag:
    """Read every whole record of `mcap_path`; never raises for damaged content."""
    mcap_path = Path(mcap_path)
    try:
        content = mcap_path.read_bytes()
    except OSError as error:
        raise BagReadError(f'cannot read {mcap_path}: {error}') from None
    stream = io.BytesIO(content)
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    raw: list[tuple[int, int, int, bytes]] = []
    records: list[tuple[str, dict[str, str]]] = []
    problems: list[str] = []
    complete_chunks = readable = 0
    footer = False

    def take(record) -> None:
        if isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Channel):
            channels[record.id] = record
        elif isinstance(record, Message):
            # Resolved after the scan: a channel may be defined only in the summary's
            # repeated channel records (when the chunk that defined it is damaged).
            raw.append((record.channel_id, record.log_time, record.publish_time, record.data))

    reader = StreamReader(stream, emit_chunks=True, record_size_limit=len(content))
    try:
        for record in reader.records:
            if isinstance(record, Chunk):
                try:
                    inner = breakup_chunk(record, validate_crc=True)
                except Exception as error:  # noqa: BLE001 - damaged data raises anything
                    problems.append(f'chunk ending at byte {stream.tell()} is damaged '
                                    f'({error}); its messages are lost')
                else:
                    for item in inner:
                        take(item)
                    complete_chunks += 1
            elif isinstance(record, Metadata):
                records.append((record.name, dict(record.metadata)))
            elif isinstance(record, Footer):
                footer = True
            else:
                take(record)
            readable = stream.tell()
    except Exception as error:  # noqa: BLE001 - a cut-off or garbled record raises anything
        if readable == 0 and not content.startswith(b'\x89MCAP0\r\n'):
            raise BagReadError(f'{mcap_path} is not an MCAP file') from None
        if readable == len(content):
            problems.append(f'the file ends after byte {readable} without its summary '
                            '(writing was interrupted)')
        else:
            problems.append(f'the file is cut short or garbled at byte {readable} of '
                            f'{len(content)}: the record there is incomplete '
                            f'({type(error).__name__}); no summary')
    if footer:
        readable = len(content)
    elif not problems:
        problems.append(f'the file has no footer (writing was interrupted at byte '
                        f'{len(content)})')

    messages = [BagMessage(channels[channel_id].topic, log_time, publish_time, data)
                for channel_id, log_time, publish_time, data in raw if channel_id in channels]
    if len(messages) < len(raw):
        unknown = sorted({item[0] for item in raw} - set(channels))
        problems.append(f'{len(raw) - len(messages)} messages refer to channels {unknown} '
                        'whose definition is lost')
    messages.sort(key=lambda message: message.log_time_ns)  # stable: file order on ties
    counts: dict[str, int] = {}
    for message in messages:
        counts[message.topic] = counts.get(message.topic, 0) + 1
    topics = {}
    for channel in channels.values():
        schema = schemas.get(channel.schema_id)
        if schema is None:
            problems.append(f'topic {channel.topic} has no schema')
        topics[channel.topic] = BagTopic(
            name=channel.topic, msgtype=schema.name if schema else '',
            offered_qos_profiles=channel.metadata.get('offered_qos_profiles', ''),
            type_hash=channel.metadata.get('topic_type_hash', ''),
            schema_encoding=schema.encoding if schema else '',
            schema_text=_decoded(schema.data) if schema else '',
            message_count=counts.get(channel.topic, 0))
    return Bag(path=Path(bag_path or mcap_path), mcap_path=mcap_path, topics=topics,
               messages=messages, metadata_records=records, file_size=len(content),
               complete_chunks=complete_chunks, readable_bytes=readable, footer_found=footer,
               problems=problems)


def locate_mcap(path: Path) -> tuple[Path, Path | None, list[str]]:
    """(MCAP file, metadata.yaml or None, notes) of a bag directory or a bare .mcap file."""
    path = Path(path)
    if path.is_file():
        metadata = path.parent / 'metadata.yaml'
        return path, metadata if metadata.is_file() else None, []
    if not path.is_dir():
        raise BagReadError(f'no bag at {path}: neither a bag directory nor an .mcap file')
    metadata = path / 'metadata.yaml'
    if metadata.is_file():
        try:
            information = (yaml.safe_load(metadata.read_text()) or {})[
                'rosbag2_bagfile_information']
            files = [path / name for name in information['relative_file_paths']]
        except (yaml.YAMLError, KeyError, TypeError) as error:
            files = sorted(path.glob('*.mcap'))
            notes = [f'{metadata} is unreadable ({error}); reading the bare MCAP']
            if len(files) == 1:
                return files[0], None, notes
            raise BagReadError(f'{metadata} is unreadable ({error}) and {path} holds '
                               f'{len(files)} .mcap files') from None
        if len(files) != 1:
            raise BagReadError(f'{metadata}: bags split into {len(files)} files are not '
                               'supported (the recorder writes one file per episode)')
        if not files[0].is_file():
            raise BagReadError(f'{metadata} names {files[0].name}, which is missing from '
                               f'{path}')
        return files[0], metadata, []
    files = sorted(path.glob('*.mcap'))
    if len(files) != 1:
        raise BagReadError(f'{path} has no metadata.yaml and {len(files)} .mcap files '
                           '(expected one)')
    return files[0], None, [f'{path} has no metadata.yaml; read the bare MCAP {files[0].name}']


def read_bag(path: str | Path, *, allow_damaged: bool = False) -> Bag:
    """Scan a bag and check it against its metadata.yaml.

    Raises BagReadError naming the file and the salvageable part when the bag is damaged
    (truncated, corrupt chunk, counts disagreeing with metadata.yaml), unless
    `allow_damaged`, which returns what could be read with `problems` listed.
    """
    path = Path(path)
    mcap_path, metadata_path, notes = locate_mcap(path)
    bag = scan_mcap(mcap_path, path)
    bag.notes += notes
    if metadata_path is not None:
        try:
            bag.metadata_yaml = yaml.safe_load(metadata_path.read_text())[
                'rosbag2_bagfile_information']
        except (yaml.YAMLError, KeyError, TypeError) as error:
            bag.notes.append(f'{metadata_path} is unreadable ({error}); read the bare MCAP')
        else:
            _check_against_metadata(bag, metadata_path)
    if bag.damaged and not allow_damaged:
        raise BagReadError(bag.describe_damage())
    return bag


def _check_against_metadata(bag: Bag, metadata_path: Path) -> None:
    information = bag.metadata_yaml
    try:
        expected = {entry['topic_metadata']['name']: int(entry['message_count'])
                    for entry in information['topics_with_message_count']}
        total = int(information['message_count'])
    except (KeyError, TypeError, ValueError) as error:
        bag.notes.append(f'{metadata_path} lacks topic counts ({error})')
        return
    found = {name: topic.message_count for name, topic in bag.topics.items()}
    if {k: v for k, v in expected.items() if v} != {k: v for k, v in found.items() if v} \
            or total != bag.message_count:
        bag.problems.append(f'{metadata_path} lists {total} messages {expected}, the MCAP '
                            f'holds {bag.message_count} {found}')
