"""Writing one episode bag off the receiving thread (pure: no rclpy).

The recorder's executor thread only timestamps each message and puts it on a queue
(`submit`); a dedicated writer thread wakes every `flush_period` seconds, writes everything
queued into the shared `BagWriter` in one call, ends the chunk, flushes and fsyncs the file,
so compressing a chunk or a slow disk never delays taking messages out of DDS. A crash
(SIGKILL, power loss) loses at most the last `flush_period` of the episode, and
`recover_bag` rebuilds the rest. Writing only at the flush costs nothing in crash safety
(a message is safe only once its chunk is on disk) and saves CPU: one wake-up per period
instead of one per message, and the writer's code stays warm for the whole batch. A write
error (disk full, file too large) stops writing, not the node:
the error is kept and reported, later messages are counted as dropped.
"""

from __future__ import annotations

import queue
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Mapping

from belt_common.bags import BagError, BagWriter


@dataclass
class EpisodeSummary:
    bag: Path
    received: dict[str, int]
    written: dict[str, int]
    error: str | None
    write_seconds: float  # CPU time the writer thread spent writing, flushing, syncing

    @property
    def dropped(self) -> dict[str, int]:
        return {topic: count - self.written.get(topic, 0)
                for topic, count in self.received.items()}

    def describe(self) -> str:
        written = sum(self.written.values())
        text = (f'episode {self.bag}: received {self.received}, written {self.written}, '
                f'dropped {sum(self.dropped.values())}; writer busy {self.write_seconds:.3f} s '
                f'({written / max(self.write_seconds, 1e-9):.0f} msg/s)')
        return text + (f'; ERROR: {self.error}' if self.error else '')


class EpisodeWriter:
    """An open episode bag with its writer thread; `close()` drains, closes and summarises."""

    def __init__(self, bag_path: Path, *, flush_period: float,
                 custom_metadata: Mapping[str, str] | None = None,
                 on_error: Callable[[str], None] | None = None) -> None:
        self.bag_path = Path(bag_path)
        self.flush_period = float(flush_period)
        self.received: dict[str, int] = {}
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
        self.received[topic] += 1
        self._queue.put((topic, log_time_ns, data, publish_time_ns))  # as write_many takes it

    @property
    def written(self) -> dict[str, int]:
        return dict(self._bag.counts)

    def close(self) -> EpisodeSummary:
        """Write everything submitted so far, close the bag and report the counts."""
        self._stopping.set()  # the writer wakes, writes what is queued and ends
        self._thread.join()
        began = time.thread_time()
        with self._lock:
            # Even after a write error: closing keeps what the file holds readable if the
            # disk allows it now, and releases the file either way.
            self._guard(self._bag.close)
        self.write_seconds += time.thread_time() - began
        return EpisodeSummary(self.bag_path, dict(self.received), self.written, self.error,
                              self.write_seconds)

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
            batch = []
            try:
                while True:
                    batch.append(self._queue.get_nowait())
            except queue.Empty:
                pass
            if not batch:
                continue
            # CPU time of this thread: what writing costs, without the time spent waiting
            # for the GIL while the executor thread takes messages.
            began = time.thread_time()
            with self._lock:
                if self.error is None:
                    self._guard(lambda: self._bag.write_many(batch))
                if self.error is None and not stopping:  # close() flushes and syncs itself
                    self._guard(lambda: self._bag.flush(sync=True))
            self.write_seconds += time.thread_time() - began
