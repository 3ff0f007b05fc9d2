"""What an episode's bag must hold, worked out while it is recorded (pure: no rclpy).

- `SimClock`: the sim time at any instant, from the /clock messages taken, so that a
  message's log time is the sim time when the middleware received it (what rosbag2 records
  with `--use-sim-time`, without the executor's delay, or a resent /clock's, blurring it).
- `TopicAccount`: per topic, the messages its publisher sent, from the DDS publication
  sequence numbers each message carries: a hole in the numbers is a message that never
  reached the recorder, whichever side dropped it (a publisher history overwritten before
  the recorder's middleware got it, or a subscription queue that overflowed because the
  recorder fell behind, which DDS reports to nobody).
- `episode_report`: the stop answer, per topic expected / received / written / lost.
"""

from __future__ import annotations

import bisect
import struct
from collections.abc import Mapping
from dataclasses import dataclass

# A sequence number above this is the middleware saying it has none (rmw's "unsupported").
MAX_SEQUENCE_NUMBER = 2 ** 63 - 1


def clock_time_ns(cdr: bytes | memoryview) -> int:
    """The time (ns) in a serialized rosgraph_msgs/Clock; ValueError if it is not one.

    CDR: a 4-byte encapsulation header (second byte 1: little endian, 0: big endian), then
    builtin_interfaces/Time as int32 sec and uint32 nanosec.
    """
    data = bytes(cdr[:12])
    if len(data) < 12 or data[0] != 0 or data[1] not in (0, 1):
        raise ValueError(f'not a serialized rosgraph_msgs/Clock ({len(cdr)} bytes)')
    sec, nanosec = struct.unpack('<iI' if data[1] == 1 else '>iI', data[4:12])
    if sec < 0 or nanosec >= 1_000_000_000:
        raise ValueError(f'/clock time out of range: {sec} s {nanosec} ns')
    return sec * 1_000_000_000 + nanosec


class SimClock:
    """The sim time at a given instant, from the /clock messages taken and when they were
    published, so that a message's log time is the sim time when it was received.

    `add(published_ns, sim_ns)` for each /clock, in the order taken (its publisher's order:
    DDS delivers one writer's samples in order); `at(received_ns)` is the sim time of the
    newest /clock published at or before `received_ns`, or `start_ns` (the sim time the
    episode began at) before the first. Keyed on publication, not on reception: a /clock
    that DDS had to resend reaches the recorder late, and the messages received meanwhile
    still get the sim time of their instant. `covers(received_ns)` says whether `at` is
    final for that instant (a /clock published later has been taken); until then a message
    waits to be stamped. All times of one machine's clock (DDS's source and reception
    stamps). Only the latest `keep` clocks are kept; an instant before all of them gets the
    oldest kept.
    """

    def __init__(self, start_ns: int, keep: int = 4096) -> None:
        self.start_ns = int(start_ns)
        self._keep = keep
        self._published: list[int] = []
        self._sim: list[int] = []
        self._trimmed = False

    def add(self, published_ns: int, sim_ns: int) -> None:
        if self._published and published_ns < self._published[-1]:
            published_ns = self._published[-1]  # (a second /clock publisher: keep it sorted)
        self._published.append(published_ns)
        self._sim.append(sim_ns)
        if len(self._published) > 2 * self._keep:
            del self._published[:self._keep], self._sim[:self._keep]
            self._trimmed = True

    def at(self, received_ns: int) -> int:
        index = bisect.bisect_right(self._published, received_ns) - 1
        if index >= 0:
            return self._sim[index]
        return self._sim[0] if self._trimmed else self.start_ns

    def covers(self, received_ns: int) -> bool:
        return bool(self._published) and self._published[-1] > received_ns

    @property
    def newest_ns(self) -> int | None:
        """The sim time of the newest /clock taken (the recorder's progress)."""
        return self._sim[-1] if self._sim else None


@dataclass
class TopicAccount:
    """What one topic's publisher sent during the episode and what the recorder took.

    `expected` is the publisher's own count, from the DDS publication sequence numbers of the
    messages received: the span from the first to the last, per run of increasing numbers (a
    publisher that restarts begins a new run at 1), closed by the first message published
    after the episode (`close_at`). It is known only for a topic with one publisher at a
    time (the numbers of several interleave) on a middleware that numbers messages;
    otherwise None, and `lost` falls back to what DDS itself reported lost. A message lost
    before the first one received, or at the end of a topic that stopped publishing before
    the stop, cannot be seen.
    """

    received: int = 0
    runs: int = 0
    numbered_span: int = 0   # the sum over runs of last - first + 1
    unnumbered: int = 0      # messages the middleware gave no sequence number
    publishers: int = 0      # the most publishers the topic had at once
    dds_lost: int = 0        # DDS's message-lost count (publisher-side losses it noticed)
    _last: int | None = None

    def count(self, sequence_number: int | None) -> None:
        self.received += 1
        if sequence_number is None or not 0 < sequence_number <= MAX_SEQUENCE_NUMBER:
            self.unnumbered += 1
            return
        if self._last is None or sequence_number <= self._last:
            self.runs += 1
            self.numbered_span += 1
        else:
            self.numbered_span += sequence_number - self._last
        self._last = sequence_number

    def close_at(self, sequence_number: int | None) -> None:
        """The publisher's first message after the episode: the ones between the last
        received and it were the episode's, and lost."""
        if self._last is not None and sequence_number is not None and \
                self._last < sequence_number <= MAX_SEQUENCE_NUMBER:
            self.numbered_span += sequence_number - self._last - 1
            self._last = sequence_number - 1

    def saw_publishers(self, count: int) -> None:
        self.publishers = max(self.publishers, count)

    @property
    def expected(self) -> int | None:
        if self.unnumbered or self.publishers > 1:
            return None
        return self.numbered_span

    @property
    def lost(self) -> int:
        """By the numbers when they are known: DDS also counts as lost the history a
        transient-local publisher no longer had when the recorder subscribed (earlier
        latched messages, not the episode's)."""
        expected = self.expected
        return self.dds_lost if expected is None else expected - self.received


def episode_report(*, bag: str, accounts: Mapping[str, TopicAccount],
                   written: Mapping[str, int], error: str | None, write_seconds: float,
                   log_clock: str, start_ns: int | None, end_ns: int | None,
                   drained: bool, waiting_for: list[str] | None = None) -> dict:
    """The recorder's stop answer (a JSON object): is every published message in the bag?

    Per topic: expected (the publisher's count, None if it cannot be known), received (taken
    by the recorder), written (in the bag), lost (expected - received, or DDS's count),
    dropped (received - written: a write error), complete. The episode is complete when no
    topic lost or dropped a message, the bag was written without error and the recorder
    took everything that had arrived by the stop (`drained`).
    """
    topics = {}
    for topic, account in accounts.items():
        wrote = int(written.get(topic, 0))
        entry = {'expected': account.expected, 'received': account.received,
                 'written': wrote, 'lost': account.lost,
                 'dropped': account.received - wrote, 'dds_lost': account.dds_lost,
                 'publishers': account.publishers}
        entry['complete'] = entry['lost'] == 0 and entry['dropped'] == 0
        topics[topic] = entry
    known = [entry['expected'] for entry in topics.values() if entry['expected'] is not None]
    complete = (error is None and drained and all(e['complete'] for e in topics.values()))
    written_total = sum(e['written'] for e in topics.values())
    return {
        'bag': bag,
        'complete': complete,
        'expected': sum(known) if len(known) == len(topics) else None,
        'received': sum(e['received'] for e in topics.values()),
        'written': written_total,
        'lost': sum(e['lost'] for e in topics.values()),
        'dropped': sum(e['dropped'] for e in topics.values()),
        'unchecked': sorted(t for t, e in topics.items() if e['expected'] is None),
        'waiting_for_publishers': sorted(waiting_for or []),
        'topics': topics,
        'log_time': {'clock': log_clock, 'start_ns': start_ns, 'end_ns': end_ns},
        'drained': drained,
        'error': error,
        'writer_busy_s': round(write_seconds, 6),
        'write_msgs_per_s': round(written_total / write_seconds, 1) if write_seconds > 0
        else None,
    }


def describe_report(report: Mapping) -> str:
    """One line for the log: the verdict and what is missing where."""
    short = {t: e['lost'] for t, e in report['topics'].items() if e['lost']}
    verdict = 'complete' if report['complete'] else 'INCOMPLETE'
    text = (f"episode {report['bag']}: {verdict}; received {report['received']}, written "
            f"{report['written']}, lost {report['lost']}"
            + (f' {short}' if short else '') + f", dropped {report['dropped']}")
    if not report['drained']:
        text += '; the recorder did not take everything that had arrived by the stop'
    return text + (f"; ERROR: {report['error']}" if report['error'] else '')
