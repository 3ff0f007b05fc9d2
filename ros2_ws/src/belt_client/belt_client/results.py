"""What the client's calls return: frozen dataclasses read from the graph's JSON answers."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class ResetResult:
    """A reset of the sim (`/sim/reset`): the instance it made and when its episode begins."""
    seed: int          # the truth seed asked for (-1: the nominal world)
    sim_time_s: float  # sim time of the episode's first state
    truth: dict        # the instance's truth (/sim/truth: target offset, belt, ...)

    @classmethod
    def from_answer(cls, seed: int, answer: dict) -> ResetResult:
        return cls(seed=seed, sim_time_s=float(answer['sim_time_s']), truth=answer['truth'])


@dataclass(frozen=True)
class FollowResult:
    """A reference followed: its start, length, and the sim's release and hold, in sim s."""
    start_s: float
    duration_s: float  # 0 for an episode without a reference (the arm held still)
    release_at_s: float
    hold_at_s: float


@dataclass(frozen=True)
class Evaluation:
    """The sim's judgement of the belt where it held (`/sim/evaluate`)."""
    success: bool
    peak_tension_n: float  # NaN when the sim reported none
    metrics: dict          # every figure /sim/evaluate answered

    @classmethod
    def from_metrics(cls, metrics: dict) -> Evaluation:
        return cls(success=bool(metrics['success']),
                   peak_tension_n=float(metrics.get('peak_tension_n', math.nan)),
                   metrics=metrics)


@dataclass(frozen=True)
class EpisodeMetadata:
    """What the recorder writes into an episode's bag (its `episode.*` parameters)."""
    path_id: str
    operator: str  # 'simulated' or 'none'
    seed: int
    notes: str = ''


@dataclass(frozen=True)
class RecordingReport:
    """The recorder's answer to `/recorder/stop`: the bag and its per-topic accounting."""
    bag: Path
    complete: bool
    report: dict  # the whole answer (received, written, lost per topic, ...)

    @classmethod
    def from_answer(cls, answer: dict) -> RecordingReport:
        return cls(bag=Path(answer['bag']), complete=bool(answer['complete']), report=answer)


@dataclass(frozen=True)
class EpisodeResult:
    """One episode as CellClient.run_episode ran it."""
    reset: ResetResult
    following: FollowResult
    evaluation: Evaluation
    recording: RecordingReport
    followed_path: bool  # False: no path was given, the arm held still

    @property
    def success(self) -> bool:
        """The sim judged the belt seated, after a path was followed."""
        return self.evaluation.success and self.followed_path
