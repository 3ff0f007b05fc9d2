"""What a replay publishes, when, and with which QoS (pure: no rclpy).

The player (`player.py`) is a thin ROS layer over this: it asks `plan_playback` for the
messages to publish and `offer_qos` for each topic's publisher QoS, and publishes message
i at `PlaybackPlan.wall_offset_ns(i)` after its start on the monotonic clock.
"""

from __future__ import annotations

from dataclasses import dataclass

from belt_common.bags import parse_qos_profiles
from demo_recorder.bag_reader import Bag, BagMessage

CLOCK_TOPIC = '/clock'
# DDS does not propagate a publisher's history, so bags record `history: unknown, depth: 0`.
# Replay keeps the last 5000 messages per topic (10 s at 500 Hz), as the cell's state
# publishers do: a reliable subscriber starved of the CPU for a moment still gets every
# message resent (Fast DDS resends on a 3 s heartbeat; docs/DEMO_RECORDER.md).
REPLAY_HISTORY_DEPTH = 5000
_COMPATIBILITY_KEYS = ('reliability', 'durability', 'deadline', 'liveliness',
                       'liveliness_lease_duration')


@dataclass(frozen=True)
class OfferedQos:
    reliability: str  # rmw names: reliable, best_effort, ...
    durability: str  # volatile, transient_local, ...
    depth: int
    deadline_ns: int
    lifespan_ns: int
    liveliness: str
    liveliness_lease_duration_ns: int


def _nanoseconds(duration: dict) -> int:
    return int(duration['sec']) * 1_000_000_000 + int(duration['nsec'])


# rosbag2 metadata before version 9 stored policies as rmw enum numbers.
_V8_NAMES = {'reliability': {0: 'system_default', 1: 'reliable', 2: 'best_effort'},
             'durability': {0: 'system_default', 1: 'transient_local', 2: 'volatile'},
             'liveliness': {0: 'system_default', 1: 'automatic', 3: 'manual_by_topic'}}


def _policy(profile: dict, key: str) -> str:
    value = profile[key]
    if isinstance(value, int):
        return _V8_NAMES[key].get(value, 'system_default')
    return str(value)


def offer_qos(offered_qos_profiles: str) -> OfferedQos:
    """The QoS to replay a topic with, from the profiles its publishers offered.

    As `ros2 bag play`: if every recorded publisher offered the same compatibility-relevant
    policies, offer those (reliability, durability, deadline, lifespan, liveliness); else,
    or without a recording of them, rosbag2's default (reliable, volatile).
    """
    profiles = parse_qos_profiles(offered_qos_profiles)
    infinite = 2 ** 63 - 1
    if not profiles or any(
            [p[k] for k in _COMPATIBILITY_KEYS] != [profiles[0][k] for k in _COMPATIBILITY_KEYS]
            for p in profiles):
        return OfferedQos('reliable', 'volatile', REPLAY_HISTORY_DEPTH, infinite, infinite,
                          'system_default', infinite)
    first = profiles[0]
    return OfferedQos(_policy(first, 'reliability'), _policy(first, 'durability'),
                      REPLAY_HISTORY_DEPTH, _nanoseconds(first['deadline']),
                      _nanoseconds(first['lifespan']), _policy(first, 'liveliness'),
                      _nanoseconds(first['liveliness_lease_duration']))


@dataclass
class PlaybackPlan:
    messages: list[BagMessage]  # in log-time order
    origin_ns: int  # bag time that playback starts from
    rate: float

    def wall_offset_ns(self, index: int) -> int:
        """When message `index` is due, in ns of the monotonic clock after playback start."""
        return int((self.messages[index].log_time_ns - self.origin_ns) / self.rate)

    def bag_time_ns(self, wall_elapsed_ns: int) -> int:
        """The bag time `wall_elapsed_ns` after playback start (what /clock publishes)."""
        return self.origin_ns + int(wall_elapsed_ns * self.rate)

    @property
    def duration_ns(self) -> int:
        return self.wall_offset_ns(len(self.messages) - 1) if self.messages else 0


def plan_playback(bag: Bag, *, topics: list[str] | None, start_offset: float, rate: float,
                  publish_clock: bool) -> PlaybackPlan:
    """Select messages by topic and start offset (s after the bag's first message).

    Raises ValueError naming the bag for unknown topics, a bad rate, an offset past the
    end, or log times that are all equal. With `publish_clock`, a recorded /clock is left
    out (the player publishes its own).
    """
    if not rate > 0.0:
        raise ValueError(f'rate must be > 0 (got {rate})')
    if bag.message_count > 1 and bag.start_ns == bag.end_ns:
        raise ValueError(
            f'bag {bag.path}: all {bag.message_count} messages have the same log time '
            f'({bag.start_ns} ns), so it holds no pace to replay them at (a recorder on '
            f'use_sim_time whose clock never ran wrote it); refusing to play it in one burst')
    if start_offset < 0.0:
        raise ValueError(f'start_offset must be >= 0 s (got {start_offset})')
    available = set(bag.topics)
    selected = set(available if not topics else topics)
    unknown = sorted(selected - available)
    if unknown:
        raise ValueError(f'bag {bag.path} has no topic {unknown}; it has {sorted(available)}')
    if publish_clock:
        selected.discard(CLOCK_TOPIC)
    origin = bag.start_ns + int(start_offset * 1e9)
    if bag.messages and origin > bag.end_ns:
        raise ValueError(f'start_offset {start_offset} s is past the end of bag {bag.path} '
                         f'({(bag.end_ns - bag.start_ns) * 1e-9:.3f} s long)')
    messages = [m for m in bag.messages if m.topic in selected and m.log_time_ns >= origin]
    return PlaybackPlan(messages, origin, rate)
