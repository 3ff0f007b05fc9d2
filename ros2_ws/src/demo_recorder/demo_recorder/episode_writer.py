"""Writing one episode bag off the receiving thread (pure: no rclpy).

The recorder's intake thread only timestamps the messages it takes and puts each batch on
a queue (`submit_many`); a dedicated writer thread wakes every `flush_period` seconds,
writes everything queued into the shared `BagWriter` in one call, ends the chunk, flushes
and fsyncs the file, so compressing a chunk or a slow disk never delays taking messages out
of DDS. A crash (SIGKILL, power loss) loses at most the last `flush_period` of the episode,
and `recover_bag` rebuilds the rest. Writing only at the flush costs nothing in crash safety
(a message is safe only once its chunk is on disk) and saves CPU: one wake-up per period
instead of one per message, and the writer's code stays warm for the whole batch.
`queued` is what waits for the writer: the intake stops taking beyond a limit, so a writer
that cannot keep up holds the lockstep back instead of filling the memory.
A write error (disk full, file too large) stops writing, not the node: the error is kept
and reported, later messages are counted as dropped.
"""

from __future__ import annotations

import functools
import queue
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

from belt_common.bags import BagError, BagWriter


@dataclass
class EpisodeSummary:
    bag: Path
    received: dict[str, int]
    written: dict[str, int]
    error: str | None
    write_seconds: float  # CPU time the writer thread spent writing, flushing, syncing
    metadata: dict        # what metadata.yaml says (rosbag2_bagfile_information)

    @property
    def dropped(self) -> dict[str, int]:
        return {topic: count - self.written.get(topic, 0)
                for topic, count in self.received.items()}


class EpisodeWriter:
    """An open episode bag with its writer thread; `close()` drains, closes and summarises."""

    def __init__(self, bag_path: Path, *, flush_period: float,
                 custom_metadata: Mapping[str, str] | None = None,
                 on_error: Callable[[str], None] | None = None,
                 test_stall: float = 0.0) -> None:
        self.bag_path = Path(bag_path)
        self.flush_period = float(flush_period)
        # TEST ONLY: wall seconds the writer thread sleeps before each batch (a slow disk).
        self.test_stall = float(test_stall)
        self.received: dict[str, int] = {}
        # Each counter is written by one thread only (submitted: the receiving side, taken:
        # the writer), so their difference needs no lock.
        self._submitted = 0
        self._taken = 0
        self.error: str | None = None
        self.write_seconds = 0.0
        self._on_error = on_error
        self._lock = threading.Lock()
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._stopping = threading.Event()
        self._bag = BagWriter(self.bag_path, custom_metadata=custom_metadata)  # BagError
        self._thread = threading.Thread(target=self._run, name='episode_writer', daemon=True)
        self._thread.start()

    # --- called from the receiving side ---------------------------------------------------
    def add_topic(self, topic: str, msgtype: str, offered_qos_profiles: str) -> None:
        with self._lock:
            self._bag.add_topic(topic, msgtype, offered_qos_profiles)
        self.received[topic] = 0

    def has_topic(self, topic: str) -> bool:
        return topic in self.received

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        with self._lock:
            self._guard(lambda: self._bag.add_metadata(name, data))

    def set_custom_data(self, data: Mapping[str, str]) -> None:
        with self._lock:
            for key, value in data.items():
                self._bag.set_custom_data(key, value)

    def submit(self, topic: str, log_time_ns: int, publish_time_ns: int, data: bytes) -> None:
        self.submit_many([(topic, log_time_ns, data, publish_time_ns)])

    def submit_many(self, messages: list[tuple[str, int, bytes, int]]) -> None:
        """Queue `(topic, log_time_ns, data, publish_time_ns)` messages, as write_many takes
        them, on topics added before."""
        received = self.received
        for message in messages:
            received[message[0]] += 1
        self._submitted += len(messages)
        self._queue.put(messages)

    @property
    def queued(self) -> int:
        """Messages submitted and not yet taken by the writer thread."""
        return self._submitted - self._taken

    @property
    def written(self) -> dict[str, int]:
        return dict(self._bag.counts)

    def close(self) -> EpisodeSummary:
        """Write everything submitted so far, close the bag and report the counts."""
        self._stopping.set()  # the writer wakes, writes what is queued and ends
        self._thread.join()
        began = time.thread_time()
        information = self._bag.metadata()
        with self._lock:
            # Even after a write error: closing keeps what the file holds readable if the
            # disk allows it now, and releases the file either way.
            self._guard(self._bag.close)
        self.write_seconds += time.thread_time() - began
        return EpisodeSummary(self.bag_path, dict(self.received), self.written, self.error,
                              self.write_seconds, information)

    # --- writer thread ----------------------------------------------------------------------
    def _guard(self, action) -> None:
        try:
            action()
        except Exception as error:  # noqa: BLE001 - the writer thread must never die silently
            if self.error is None:
                self.error = str(error) if isinstance(error, BagError) else \
                    f'bag {self.bag_path}: {type(error).__name__}: {error}'
                if self._on_error is not None:
                    self._on_error(self.error)

    def _run(self) -> None:
        """Every flush period (and once more on close): write what is queued, flush, fsync."""
        stopping = False
        while not stopping:
            stopping = self._stopping.wait(self.flush_period)
            if self.test_stall > 0.0 and not stopping:
                time.sleep(self.test_stall)
            batch = []
            try:
                while True:
                    batch.extend(self._queue.get_nowait())
            except queue.Empty:
                pass
            self._taken += len(batch)
            if not batch:
                continue
            # CPU time of this thread: what writing costs, without the time spent waiting
            # for the GIL while the intake thread takes messages.
            began = time.thread_time()
            with self._lock:
                if self.error is None:
                    self._guard(functools.partial(self._bag.write_many, batch))
                if self.error is None and not stopping:  # close() flushes and syncs itself
                    self._guard(lambda: self._bag.flush(sync=True))
            self.write_seconds += time.thread_time() - began
