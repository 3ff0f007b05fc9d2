"""An episode's timing: the settles on sim time, the timeouts, the release and the hold."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

RESET_SETTLE = 0.6  # s of sim time after a reset: the controller's 0.5 s wrench tare window
# s of sim time from a reset (or from now) to the reference's start: the tare window and
# the client's latency in publishing it (sim time runs while it does).
START_DELAY = 2.0


@dataclass(frozen=True)
class EpisodeTiming:
    """Seconds: the settles on sim time, the timeouts on wall time."""
    settle_before_release: float = 1.0  # after the reference ends, still holding the belt
    settle_after_release: float = 1.0   # after letting go, before the sim evaluates the belt
    wall_timeout: float = 180.0         # an episode's waits (following, the hold)
    service_timeout: float = 60.0       # a service call, a parameter, a latched message

    def __post_init__(self) -> None:
        for field in fields(self):
            value = getattr(self, field.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value) or value < 0.0:
                raise ValueError(f'EpisodeTiming.{field.name} must be a finite number of '
                                 f'seconds >= 0, got {value!r}')


def milliseconds(seconds: float) -> float:
    """`seconds` rounded up to a whole ms: episode times that come out the same numbers
    whatever sim time the episode starts at."""
    return math.ceil(round(seconds * 1000.0, 6)) / 1000.0


def release_and_hold(start_s: float, duration_s: float,
                     timing: EpisodeTiming) -> tuple[float, float]:
    """When the sim lets go of the belt (the reference's end + settle_before_release) and when
    it holds (settle_after_release later), in sim seconds, for a reference from `start_s`."""
    release_at = start_s + milliseconds(duration_s + timing.settle_before_release)
    return release_at, release_at + milliseconds(timing.settle_after_release)
