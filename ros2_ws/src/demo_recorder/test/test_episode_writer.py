"""EpisodeWriter (no rclpy): every submitted message is written; each period ends on disk."""

import io
import threading
import time

from mcap.exceptions import EndOfFile
from mcap.records import Message
from mcap.stream_reader import StreamReader
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from demo_recorder.episode_writer import EpisodeWriter

FLUSH_PERIOD = 0.05
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
CLOCK = bytes(TYPESTORE.serialize_cdr(TYPESTORE.types['rosgraph_msgs/msg/Clock'](
    TYPESTORE.types['builtin_interfaces/msg/Time'](7, 5)), 'rosgraph_msgs/msg/Clock'))


def messages_on_disk(mcap_path) -> int:
    """Messages a crash now would leave readable (the complete chunks in the file)."""
    found = 0
    try:
        for record in StreamReader(io.BytesIO(mcap_path.read_bytes())).records:
            found += isinstance(record, Message)
    except EndOfFile:
        pass
    return found


def test_every_message_is_written_and_each_flush_period_reaches_the_disk(tmp_path):
    episode = EpisodeWriter(tmp_path / 'ep', flush_period=FLUSH_PERIOD)
    episode.add_topic('/clock', 'rosgraph_msgs/msg/Clock', '')

    def send(first: int, count: int) -> None:  # another thread, as the executor is
        for k in range(first, first + count):
            episode.submit('/clock', 1_000_000 * (k + 1), 1_000_000 * k, CLOCK)

    sender = threading.Thread(target=send, args=(0, 300))
    sender.start()
    sender.join()
    time.sleep(4 * FLUSH_PERIOD)
    assert messages_on_disk(episode._bag.mcap_path) == 300  # not closed: what a kill leaves
    assert episode.written == {'/clock': 300}
    send(300, 100)
    summary = episode.close()  # writes what the last period queued
    assert summary.received == summary.written == {'/clock': 400}
    assert summary.dropped == {'/clock': 0} and summary.error is None
    assert summary.write_seconds > 0
    with Reader(tmp_path / 'ep') as reader:
        stamps = [t for _, t, _ in reader.messages()]
    assert stamps == [1_000_000 * (k + 1) for k in range(400)]


def test_a_bad_stamp_is_a_reported_error_and_what_came_before_stays_readable(tmp_path):
    errors = []
    episode = EpisodeWriter(tmp_path / 'ep', flush_period=FLUSH_PERIOD, on_error=errors.append)
    episode.add_topic('/clock', 'rosgraph_msgs/msg/Clock', '')
    for k in range(10):
        episode.submit('/clock', 1_000 + k, 1_000 + k, CLOCK)
    time.sleep(4 * FLUSH_PERIOD)
    episode.submit('/clock', 2_000, -1, CLOCK)  # a negative publish stamp cannot be stored
    episode.submit('/clock', 2_001, 2_001, CLOCK)
    summary = episode.close()
    assert len(errors) == 1 and 'publish time -1' in errors[0] and str(tmp_path) in errors[0]
    assert summary.error == errors[0]
    assert summary.written == {'/clock': 10} and summary.dropped == {'/clock': 2}
    with Reader(tmp_path / 'ep') as reader:  # closed cleanly: the chunk holds no broken record
        assert [t for _, t, _ in reader.messages()] == [1_000 + k for k in range(10)]


def test_what_waits_for_a_stalled_writer_is_counted_and_all_of_it_is_written(tmp_path):
    # TEST ONLY stall: the writer sleeps 0.3 s before each period's batch (a slow disk).
    episode = EpisodeWriter(tmp_path / 'ep', flush_period=FLUSH_PERIOD, test_stall=0.3)
    episode.add_topic('/clock', 'rosgraph_msgs/msg/Clock', '')
    episode.submit_many([('/clock', 1_000 + k, CLOCK, 1_000 + k) for k in range(500)])
    assert episode.queued == 500  # the writer is still asleep
    time.sleep(0.3 + 6 * FLUSH_PERIOD)
    assert episode.queued == 0 and episode.written == {'/clock': 500}
    episode.submit_many([('/clock', 2_000 + k, CLOCK, 2_000 + k) for k in range(10)])
    summary = episode.close()  # the last batch is written without the stall
    assert summary.written == summary.received == {'/clock': 510}
    assert summary.metadata['message_count'] == 510
    assert summary.metadata['starting_time']['nanoseconds_since_epoch'] == 1_000
    assert summary.metadata['duration']['nanoseconds'] == 2_009 - 1_000
