"""The simulated person who corrects an offline path by pushing the tool (pure: no rclpy).

What the person wants (an *intention*; all see the cell as it really is, the simulator's
truth):
- `CorrectingIntention` (what the experiment uses): the person knows what works on the true
  board (the task's seating motion round the target pulley where it really is) and corrects
  the robot's path onto it where it misses, by as little as it takes; they ease off when the
  belt's pull rises towards its limit, as a hand would give way.
- `SeatingIntention`: the person knows how a belt goes on. A
  point grip brings both strands over the pulley together, so they guide the gripper along
  the task's seating motion (`TaskBoard.seating_motion`: over the far side, swing to one
  side until that strand drops into the groove, back, the same on the other side, back to
  the goal) round the target pulley where it really is, keeping pace with the reference:
  at the fraction tau of the reference's duration they want the gripper at the fraction
  tau of the seating path's length. Their correction is that point minus the reference.
- `OffsetIntention`: the target pulley sits `target_offset` away from where the planner
  believed; near the pulley the person wants the gripper shifted by that offset (weight
  rising smoothly from 0 at `engage_height` above the groove to 1 at `full_height`).

How they push. Like a person guiding a robot by hand: they see where the tool is with a
reaction delay, compare it with where they want it (the reference the robot follows, which
they see as the tool minus the controller's correction, plus their intended correction),
and push with an arm stiffness plus an integral term (they keep pushing until the tool is
where they want it, whatever the controller's own stiffness or the belt's pull), minus
damping of the tool's motion, with hand tremor as low-pass noise, never beyond their force
limit. They act only through this force: the robot moves because its compliant
controller yields to it.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class OperatorSettings:
    stiffness: float = 400.0        # N/m, a relaxed human arm guiding a tool
    integral_gain: float = 1500.0   # N/(m s): they keep pushing until it is right
    damping: float = 30.0           # N s/m
    reaction_delay: float = 0.15    # s, visual-motor delay
    force_limit: float = 30.0       # N
    noise_std: float = 0.5          # N, hand tremor
    noise_bandwidth: float = 5.0    # Hz
    engage_height: float = 0.06     # m above the target groove: correcting starts
    full_height: float = 0.02       # m: correcting fully
    integral_limit: float = 20.0    # N, of the integral term's share of the force
    ease_from: float = 28.0         # N of belt tension (70 % of the 40 N limit): easing off
    ease_gain: float = 3e-4         # m nearer the other pulley per N above ease_from
    lookahead: float = 0.012        # m along what works that they look ahead of where they were

    def __post_init__(self) -> None:
        for name in ('stiffness', 'integral_gain', 'damping', 'reaction_delay', 'force_limit',
                     'noise_std', 'noise_bandwidth', 'integral_limit', 'ease_from', 'ease_gain',
                     'lookahead'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f'operator {name} must be finite and >= 0, got {value}')
        if not self.engage_height > self.full_height:
            raise ValueError('engage_height must exceed full_height')


def _smoothstep(x: float) -> float:
    x = min(max(x, 0.0), 1.0)
    return x * x * (3.0 - 2.0 * x)


class OffsetIntention:
    """Near the target pulley, the path shifted by the pulley's true offset."""

    def __init__(self, settings: OperatorSettings, base_p_groove: np.ndarray,
                 base_offset: np.ndarray) -> None:
        """`base_p_groove`: nominal target groove centre; `base_offset`: its true offset."""
        self.settings = settings
        self.base_p_groove = np.asarray(base_p_groove, dtype=float)
        self.base_offset = np.asarray(base_offset, dtype=float)

    def correction(self, progress: float, base_p_tool: np.ndarray,
                   base_p_reference: np.ndarray, tension: float = 0.0) -> np.ndarray:
        settings = self.settings
        height = float(base_p_tool[2] - self.base_p_groove[2])
        weight = _smoothstep((settings.engage_height - height)
                             / (settings.engage_height - settings.full_height))
        return weight * self.base_offset


class SeatingIntention:
    """The gripper along the seating path (base frame, start to goal), paced by the
    reference's progress (0 at its start, 1 at its end): the path is done at `finish` of
    the reference, so that the gripper has settled at the goal when the robot's path ends."""

    def __init__(self, base_path: np.ndarray, finish: float = 0.8) -> None:
        if not 0.1 <= finish <= 1.0:
            raise ValueError(f'finish must be within [0.1, 1], got {finish}')
        self.finish = finish
        path = np.asarray(base_path, dtype=float)
        if path.ndim != 2 or path.shape[1] != 3 or len(path) < 2 or not np.all(
                np.isfinite(path)):
            raise ValueError(f'the seating path must be finite (M >= 2, 3), got {path.shape}')
        self.base_path = path
        lengths = np.linalg.norm(np.diff(path, axis=0), axis=1)
        self._arc = np.concatenate([[0.0], np.cumsum(lengths)]) / lengths.sum()

    def point(self, progress: float) -> np.ndarray:
        s = min(max(progress, 0.0), 1.0)
        return np.array([np.interp(s, self._arc, axis) for axis in self.base_path.T])

    def correction(self, progress: float, base_p_tool: np.ndarray,
                   base_p_reference: np.ndarray, tension: float = 0.0) -> np.ndarray:
        return self.point(progress / self.finish) - np.asarray(base_p_reference, dtype=float)


class CorrectingIntention:
    """What works on the true board, against where the robot's path goes.

    `base_path` is the seating motion round the target pulley where it really is (base
    frame, start to goal), what the person knows works. They follow the robot's reference
    along it: of the points of that path from where they were to `lookahead` further on,
    they take the one nearest the reference (so a swing out and back is followed out and
    back, never short-cut), and want the tool there. Their correction is that point minus
    the reference: nothing where the path already does what works, a few millimetres where
    it misses. While the belt's tension (the pull their hand feels) is above `ease_from`,
    they also give way towards the other pulley (`base_p_other`), `ease_gain` per newton
    above it, in the plate plane: that shortens the belt's path and lowers its tension."""

    SPACING = 0.0005  # m between the points the path is looked up at

    def __init__(self, settings: OperatorSettings, base_path: np.ndarray,
                 base_p_other: np.ndarray, base_normal: np.ndarray) -> None:
        path = np.asarray(base_path, dtype=float)
        if path.ndim != 2 or path.shape[1] != 3 or len(path) < 2 or not np.all(
                np.isfinite(path)):
            raise ValueError(f'the seating path must be finite (M >= 2, 3), got {path.shape}')
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0),
                                                              axis=1))])
        samples = np.arange(0.0, arc[-1] + self.SPACING, self.SPACING)
        self.points = np.column_stack([np.interp(samples, arc, axis) for axis in path.T])
        self.settings = settings
        self.base_p_other = np.asarray(base_p_other, dtype=float)
        normal = np.asarray(base_normal, dtype=float)
        self.base_normal = normal / np.linalg.norm(normal)
        self.index = 0  # where along what works the reference was last
        self._window = max(1, int(round(settings.lookahead / self.SPACING)))

    def point(self, base_p_reference: np.ndarray) -> np.ndarray:
        """The point of what works the reference is at (and remember it)."""
        window = self.points[self.index:self.index + self._window + 1]
        self.index += int(np.argmin(np.linalg.norm(window - base_p_reference, axis=1)))
        return self.points[self.index]

    def ease(self, base_p_tool: np.ndarray, tension: float) -> np.ndarray:
        """How far the person gives way to the belt's pull (m, base frame)."""
        above = tension - self.settings.ease_from
        if above <= 0.0:
            return np.zeros(3)
        towards = self.base_p_other - np.asarray(base_p_tool, dtype=float)
        towards -= (towards @ self.base_normal) * self.base_normal  # in the plate plane
        length = float(np.linalg.norm(towards))
        return np.zeros(3) if length == 0.0 else self.settings.ease_gain * above * towards / length

    def correction(self, progress: float, base_p_tool: np.ndarray,
                   base_p_reference: np.ndarray, tension: float = 0.0) -> np.ndarray:
        reference = np.asarray(base_p_reference, dtype=float)
        return self.point(reference) - reference + self.ease(base_p_tool, tension)


class SimulatedOperator:
    """Force (base frame, N) the person applies to the tool at each update."""

    def __init__(self, settings: OperatorSettings, intention, seed: int = 0) -> None:
        self.settings = settings
        self.intention = intention
        self.rng = np.random.default_rng(seed)
        self.reset()

    def reset(self) -> None:
        self._seen: deque[tuple[float, np.ndarray, np.ndarray]] = deque()
        self._integral = np.zeros(3)
        self._noise = np.zeros(3)
        self._last_time: float | None = None
        self._last_tool: np.ndarray | None = None

    def force(self, t: float, base_p_tool: np.ndarray, base_p_reference: np.ndarray,
              progress: float = 0.0, tension: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """(push force, intended correction) at time t, from what the person sees now;
        `progress`: how far along its duration the reference is (0 to 1); `tension`: the
        belt's pull they feel (N)."""
        settings = self.settings
        tool, reference = np.asarray(base_p_tool, float), np.asarray(base_p_reference, float)
        self._seen.append((t, tool, reference))
        # What they react to is what they saw reaction_delay ago.
        while len(self._seen) > 1 and self._seen[1][0] <= t - settings.reaction_delay:
            self._seen.popleft()
        _, seen_tool, seen_reference = self._seen[0]
        dt = 0.0 if self._last_time is None else max(t - self._last_time, 0.0)
        velocity = (np.zeros(3) if self._last_tool is None or dt == 0.0
                    else (tool - self._last_tool) / dt)
        self._last_time, self._last_tool = t, tool
        # They react to the tool as they saw it, but know the pace of what they intend:
        # the intention is taken at the current progress, not the delayed one.
        intended = self.intention.correction(progress, seen_tool, seen_reference, tension)
        error = seen_reference + intended - seen_tool
        self._integral = np.clip(self._integral + settings.integral_gain * error * dt,
                                 -settings.integral_limit, settings.integral_limit)
        if dt > 0.0:
            alpha = 1.0 - math.exp(-2.0 * math.pi * settings.noise_bandwidth * dt)
            # Scaled so the filtered noise keeps its standard deviation.
            drive = self.rng.normal(0.0, settings.noise_std, 3) * math.sqrt((2 - alpha) / alpha)
            self._noise += alpha * (drive - self._noise)
        push = settings.stiffness * error + self._integral - settings.damping * velocity
        push = push + self._noise
        magnitude = float(np.linalg.norm(push))
        if magnitude > settings.force_limit:
            push *= settings.force_limit / magnitude
        return push, intended
