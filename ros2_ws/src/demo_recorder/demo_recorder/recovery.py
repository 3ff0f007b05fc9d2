"""Rebuilding a readable rosbag2 bag from an interrupted or damaged MCAP file (pure).

A recorder killed mid-episode leaves `<bag>/<bag>_0.mcap` without its summary and no
`metadata.yaml`. Everything up to the last complete chunk is intact (the recorder flushes
a chunk at least every `flush_period`), so recovery copies every message `bag_reader` can
read into a new bag written by the shared `BagWriter`, with the recorded channels (type,
schema text, QoS, type hash) and the episode's metadata records, marks it
`episode.recovered` in custom_data, and keeps the original file beside it as
`<bag>_0.mcap.interrupted`: recovery never deletes recorded data.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

from belt_common.bags import BagError, BagWriter, mcap_file_name
from demo_recorder.bag_reader import Bag, BagReadError, read_bag

INTERRUPTED_SUFFIX = '.interrupted'


@dataclass
class RecoveryReport:
    bag: Path  # the readable bag
    messages: int
    topics: dict[str, int]
    problems: list[str]  # what the damaged file had lost
    original: Path | None  # where the damaged file was kept (None: nothing to recover)

    def summary(self) -> str:
        if self.original is None:
            return f'{self.bag} is intact ({self.messages} messages); nothing to recover'
        return (f'recovered {self.messages} messages {self.topics} into {self.bag}; the '
                f'original file is kept as {self.original}; lost: {"; ".join(self.problems)}')


def _copy(bag: Bag, destination: Path) -> None:
    custom = bag.custom_data()
    custom['episode.recovered'] = 'true'
    custom.setdefault('episode.outcome', 'interrupted')
    with BagWriter(destination, custom_metadata=custom) as writer:
        for name, record in bag.metadata_records:
            if name != 'rosbag2':  # regenerated from what was recovered
                writer.add_metadata(name, record)
        for topic in bag.topics.values():
            writer.add_topic(topic.name, topic.msgtype, topic.offered_qos_profiles,
                             msgdef=topic.schema_text, type_hash=topic.type_hash)
        for message in bag.messages:
            writer.write(message.topic, message.log_time_ns, message.data,
                         message.publish_time_ns)


def recover_bag(path: str | Path, output: str | Path | None = None) -> RecoveryReport:
    """Make the bag at `path` readable again, in place or (with `output`) as a new bag.

    In place, the bag directory ends up with a fresh `<bag>_0.mcap` and `metadata.yaml`;
    a bare `.mcap` file is rebuilt into a new bag directory `<stem>_recovered` beside it.
    Raises BagReadError naming the file when nothing can be read from it.
    """
    path = Path(path)
    bag = read_bag(path, allow_damaged=True)
    intact = not bag.damaged and bag.metadata_yaml is not None
    if intact and output is None:
        return RecoveryReport(path, bag.message_count, _counts(bag), [], None)
    if not bag.topics:
        raise BagReadError(f'nothing to recover from {bag.mcap_path}: '
                           f'{"; ".join(bag.problems) or "it holds no channels"}')
    try:
        if output is not None:
            _copy(bag, Path(output))
            return RecoveryReport(Path(output), bag.message_count, _counts(bag),
                                  bag.problems, bag.mcap_path)
        if path.is_file():
            destination = path.with_name(f'{path.stem}_recovered')
            _copy(bag, destination)
            return RecoveryReport(destination, bag.message_count, _counts(bag),
                                  bag.problems, path)
        # In place: build the new bag beside the old one, then swap the files in, keeping
        # the damaged file under another name.
        staging = path.parent / f'.{path.name}.recovering'
        if staging.exists():
            shutil.rmtree(staging)
        _copy(bag, staging / path.name)
        kept = bag.mcap_path.with_name(bag.mcap_path.name + INTERRUPTED_SUFFIX)
        bag.mcap_path.replace(kept)
        (staging / path.name / mcap_file_name(path)).replace(path / mcap_file_name(path))
        (staging / path.name / 'metadata.yaml').replace(path / 'metadata.yaml')
        shutil.rmtree(staging)
    except (BagError, OSError) as error:
        raise BagReadError(f'recovering {bag.mcap_path} failed: {error}') from None
    return RecoveryReport(path, bag.message_count, _counts(bag), bag.problems, kept)


def _counts(bag: Bag) -> dict[str, int]:
    return {name: topic.message_count for name, topic in bag.topics.items()}
