"""The recorder's intake: one thread takes every recorded message out of DDS itself.

Why not the executor: rclpy's executor rebuilds its wait set for every message it hands
over, so at the experiment's thousands of messages per second it needs most of a core,
falls behind on a loaded machine, and the subscription queues overflow: DDS then replaces
the oldest unread sample without telling anyone (docs/DEMO_RECORDER.md, "Why no message is
lost"). Here the subscriptions sit in a callback
group the executor never runs, and the intake thread takes everything waiting in each of
them every `PASS_PERIOD` (take_message, as rclpy's own wait_for_message does) and polls
DDS's message-lost counts; the executor is left with the services and timers.

Per pass each message's DDS sequence number goes into its topic's `TopicAccount`, and the
messages are stamped and queued in reception order: log time = with use_sim_time the sim
time at the instant the middleware received the message (`SimClock`: the newest /clock
published by then; a message waits for that /clock if DDS has not delivered it yet), else
the middleware's reception stamp. With sim time the intake publishes its progress (the
newest /clock taken) on `~/progress`, which a fast-mode sim waits for (docs/SIM_BRIDGE.md),
and it stops taking while more than `max_queued` messages wait for the writer, so a writer
that cannot keep up holds the lockstep back too; it also sets the node's clock to that
newest /clock. `finish()` cuts the episode at the stop: it takes what was published before
then (until each topic still publishing has delivered a message published after it, whose
sequence number also tells the publisher's count up to the cut), releases the sim and
destroys the subscriptions.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

from rclpy.clock_type import ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.time import Time
from rosgraph_msgs.msg import Clock

from belt_common.rclpy_internals import message_lost_events, take_all
from belt_common.taken_by_thread import TakenByThread
from demo_recorder.episode_check import SimClock, TopicAccount, clock_time_ns
from demo_recorder.episode_writer import EpisodeWriter

CLOCK_TOPIC = '/clock'
PASS_PERIOD = 0.005       # s between passes: 20 messages a pass at the experiment's rate
# s between progress messages while /clock advances. The sim waits only for a recorder 0.5 s
# of sim time behind (its recorder_window), which 50 ms of wall time never are in lockstep;
# at 10 ms the messages took 12 % of the recorder's CPU, and woke the sim's executor as often.
PROGRESS_PERIOD = 0.05
HEARTBEAT_PERIOD = 0.1    # s between progress messages when it does not (still alive)
PENDING_LIMIT_NS = 1_000_000_000  # the longest a message waits for the /clock that stamps it
LOST_POLL_PASSES = 10     # passes between looks at DDS's message-lost counts (50 ms)
# The progress that releases the sim at the end of an episode: "everything up to the end of
# time is taken", so the sim never waits for this recorder until its next episode begins.
LOCKSTEP_RELEASED_NS = (2 ** 31 - 1) * 1_000_000_000


@dataclass
class _Subscribed:
    subscription: object
    lost_events: object | None    # DDS's message-lost status, polled (None: unsupported)
    account: TopicAccount | None  # None: taken for the sim time only, not recorded


class Intake:
    """The subscriptions of one episode and the thread that takes their messages."""

    def __init__(self, node: Node, episode: EpisodeWriter, *, sim_start_ns: int | None,
                 max_queued: int, progress_publisher=None) -> None:
        self.node = node
        self.episode = episode
        self.sim_clock = SimClock(sim_start_ns) if sim_start_ns is not None else None
        self.max_queued = max_queued
        self.progress_publisher = progress_publisher if sim_start_ns is not None else None
        self.accounts: dict[str, TopicAccount] = {}
        self.paused_s = 0.0       # wall time the intake waited for the writer
        self._group = TakenByThread()
        self._subscribed: dict[str, _Subscribed] = {}
        self._pending: list = []  # taken, waiting for the /clock that tells their sim time
        self._cut_ns: int | None = None
        self._closed: set[str] = set()  # topics seen past the cut
        self._drained = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name='recorder_intake', daemon=True)
        self._thread.start()

    # --- the executor thread's side -------------------------------------------------------
    def has_topic(self, topic: str) -> bool:
        return topic in self._subscribed

    def add(self, topic: str, message_class: type, qos: QoSProfile, publishers: int,
            record: bool = True) -> None:
        """Subscribe; `record` False: a /clock taken only to know the sim time."""
        subscription = self.node.create_subscription(
            message_class, topic, lambda *_: None, qos, raw=True, callback_group=self._group)
        account = TopicAccount() if record else None
        if account is not None:
            account.saw_publishers(publishers)
            self.accounts[topic] = account
        lost_events = message_lost_events(subscription)  # polled by the intake thread
        # Published last: the intake thread iterates over a copy of this dict.
        self._subscribed = {**self._subscribed,
                            topic: _Subscribed(subscription, lost_events, account)}

    def saw_publishers(self, topic: str, count: int) -> None:
        if topic in self.accounts:
            self.accounts[topic].saw_publishers(count)

    def unmatched(self) -> list[str]:
        """Topics whose subscription has not yet matched every publisher the graph shows."""
        return sorted(topic for topic, entry in self._subscribed.items()
                      if entry.subscription.get_publisher_count()
                      < self.node.count_publishers(topic))

    def finish(self, timeout: float) -> bool:
        """End the episode now: take every message published before this call (waiting at
        most `timeout` s), release the sim, unsubscribe. Whether all of them were taken."""
        self._cut_ns = time.time_ns()
        drained = self._drained.wait(timeout)
        self._stop.set()
        self._thread.join()
        if not drained:
            self._take_pass(final=True)  # queue what was taken, stamped as well as known
        if self.progress_publisher is not None:
            self._publish_progress(LOCKSTEP_RELEASED_NS)
        self._poll_lost()
        for entry in self._subscribed.values():
            if entry.lost_events is not None:
                entry.lost_events.destroy_when_not_in_use()
            self.node.destroy_subscription(entry.subscription)
        self._subscribed = {}
        return drained

    # --- the intake thread ----------------------------------------------------------------
    def _run(self) -> None:
        sent_at, sent = 0.0, None
        passes = 0
        while not self._stop.is_set():
            began = time.monotonic()
            passes += 1
            if passes % LOST_POLL_PASSES == 0:
                self._poll_lost()
            cut_before = self._cut_ns
            if cut_before is None and self.episode.queued > self.max_queued:
                self.paused_s += PASS_PERIOD  # the writer is behind: leave them in DDS
            elif self._take_pass() and cut_before is not None:
                self._take_pass(final=True)  # stamp what still waits for its /clock
                self._drained.set()  # everything published before the stop is in
                return
            progress = self.sim_clock.newest_ns if self.sim_clock is not None else None
            now = time.monotonic()
            if progress is not None and self.progress_publisher is not None and (
                    (progress != sent and now - sent_at >= PROGRESS_PERIOD)
                    or now - sent_at >= HEARTBEAT_PERIOD):
                self._publish_progress(progress)
                sent_at, sent = now, progress
            self._stop.wait(max(0.0, PASS_PERIOD - (time.monotonic() - began)))

    def _take_pass(self, final: bool = False) -> bool:
        """Take every waiting message, count it, and stamp and queue what can be stamped
        (all of it when `final`). After the cut, whether the episode is in: every topic that
        still gave messages published before the cut has given one published after it too.
        """
        taken = []
        now_ns = time.time_ns()
        subscribed = self._subscribed  # topics are added from the executor thread
        for topic, entry in subscribed.items():
            subscription = entry.subscription
            try:
                taken.extend((info.get('received_timestamp') or now_ns, topic, data, info)
                             for data, info in take_all(subscription, True))
            except Exception:  # noqa: BLE001 - InvalidHandle: destroyed during shutdown
                if self.node.context.ok():
                    raise
        cut = self._cut_ns
        clock = self.sim_clock
        recorded, before_cut = [], set()
        clock_moved = False
        for message in taken:
            received, topic, data, info = message
            published = info.get('source_timestamp') or received
            if topic == CLOCK_TOPIC and clock is not None:
                try:
                    clock.add(published, clock_time_ns(data))
                    clock_moved = True
                except ValueError:
                    pass  # recorded as it came; it just tells no time
            account = subscribed[topic].account
            if cut is not None and published > cut:
                # Published after the stop: not this episode's, but its number tells how
                # many of the publisher's messages came before it (the episode's tail).
                if account is not None and topic not in self._closed:
                    account.close_at(info.get('publication_sequence_number'))
                self._closed.add(topic)
                continue
            before_cut.add(topic)
            if account is not None:
                account.count(info.get('publication_sequence_number'))
                recorded.append(message)
        if clock_moved:
            self.node.get_clock().set_ros_time_override(
                Time(nanoseconds=clock.newest_ns, clock_type=ClockType.ROS_TIME))
        if clock is None:
            ready = recorded
        else:
            # A message is stamped once a /clock published after it arrived has been taken
            # (a resent /clock can come seconds late), or after PENDING_LIMIT_NS.
            waiting, ready = self._pending + recorded, []
            self._pending = []
            for message in waiting:
                if final or clock.covers(message[0]) or now_ns - message[0] > PENDING_LIMIT_NS:
                    ready.append(message)
                else:
                    self._pending.append(message)
        if ready:
            ready.sort(key=lambda message: message[0])  # reception order across topics
            batch = []
            for received, topic, data, info in ready:
                log_time = clock.at(received) if clock is not None else received
                batch.append((topic, log_time, data, info.get('source_timestamp') or log_time))
            self.episode.submit_many(batch)
        return cut is not None and before_cut <= self._closed

    def _poll_lost(self) -> None:
        """DDS's own count of messages lost on their way (a publisher's history overwritten
        before a resend could reach the recorder); the node warns when a loss shows."""
        for entry in self._subscribed.values():
            if entry.lost_events is None or entry.account is None:
                continue
            try:
                with entry.lost_events:
                    status = entry.lost_events.take_event()
            except Exception:  # noqa: BLE001 - InvalidHandle: destroyed during shutdown
                if self.node.context.ok():
                    raise
                continue
            if status is not None:
                entry.account.dds_lost = max(entry.account.dds_lost, status.total_count)

    def _publish_progress(self, sim_ns: int) -> None:
        message = Clock()
        message.clock.sec, message.clock.nanosec = divmod(sim_ns, 1_000_000_000)
        try:
            self.progress_publisher.publish(message)
        except Exception:  # noqa: BLE001 - the context went down: shutting down
            if self.node.context.ok():
                raise
