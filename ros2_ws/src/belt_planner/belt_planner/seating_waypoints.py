"""The task's waypoints: the seating motion's via points about the requested target pulley.

The seating motion (`task.seating_motion` of the task board, read through `TaskBoard`) is
a list of via points in cylindrical coordinates about the target pulley, `[angle, radius,
height]` (angle from the direction away from the start pulley, radius from the axis,
height above the groove plane), the last one being the goal. On a board whose target
pulley is moved they move with it, because they are relative to it. Each via point but
the goal is a waypoint of the planner, which may lie anywhere in a box of `ViaTolerance`
half-widths about it: candidates are drawn there (uniformly for a batch path, on a grid
ordered by distance from the via point for a plan) and the first one the feasibility
checks accept becomes the waypoint.

Between waypoints the seating motion runs linearly in the cylindrical coordinates (arcs
round the axis), from the start straight to the first; `SeatingCurve` is that curve
through the chosen waypoints, which sets each waypoint's timestep (by arc length, so the
gripper moves at an even speed) and gives the seed path its gripper points. No rclpy.
"""

from __future__ import annotations

import numpy as np

from belt_description.task_board import TaskBoard
from belt_planner.planner_config import ViaTolerance

# Points per segment of the curve used to measure its length and place points along it.
CURVE_SAMPLES = 64
# Grid points per axis of a via point's tolerance box (odd, so the via point is one).
GRID_STEPS = 5


def seating_via(board: TaskBoard) -> np.ndarray:
    """(K + 1, 3) [angle, radius, height] of the seating motion's via points, goal last."""
    return np.array([[v.angle, v.radius, v.height] for v in board.seating_motion.via])


def _unit_grid(steps: int) -> np.ndarray:
    """The grid of the unit box, nearest the centre first (ties in a fixed order)."""
    axes = np.linspace(-1.0, 1.0, steps)
    unit = np.stack(np.meshgrid(axes, axes, axes, indexing='ij'), axis=-1).reshape(-1, 3)
    return unit[np.lexsort((unit[:, 2], unit[:, 1], unit[:, 0], np.sum(unit ** 2, axis=1)))]


UNIT_GRID = _unit_grid(GRID_STEPS)


def grid_candidates(via: np.ndarray, tolerance: ViaTolerance) -> np.ndarray:
    """Points of the box about one via point (3,), nearest first (in box-normalised units;
    the via point itself first). A zero half-width keeps that coordinate."""
    points = via + UNIT_GRID * tolerance.half_widths
    if np.all(tolerance.half_widths > 0.0):
        return points
    _, first = np.unique(points, axis=0, return_index=True)  # zero half-widths repeat points
    return points[np.sort(first)]


def random_candidates(via: np.ndarray, tolerance: ViaTolerance, rng: np.random.Generator,
                      count: int) -> np.ndarray:
    """`count` points drawn uniformly in the box about one via point (3,)."""
    return via + rng.uniform(-1.0, 1.0, (count, 3)) * tolerance.half_widths


class SeatingCurve:
    """The seating motion from a start point through waypoints to the goal, board frame.

    `via` holds the waypoints and the goal, (K + 1, 3) cylindrical coordinates about the
    board's target pulley. Segment 0 runs straight from `board_p_start` to the first
    waypoint, segment k linearly in (angle, radius, height) from waypoint k - 1 to k.
    """

    def __init__(self, board: TaskBoard, board_p_start: np.ndarray, via: np.ndarray,
                 samples: int = CURVE_SAMPLES) -> None:
        via = np.asarray(via, dtype=float)
        fractions = np.linspace(0.0, 1.0, samples + 1)[:, None]
        first = board.board_p_about_target(via[:1])[0]
        segments = [np.asarray(board_p_start, dtype=float) + fractions
                    * (first - np.asarray(board_p_start, dtype=float))]
        for before, after in zip(via[:-1], via[1:]):
            segments.append(board.board_p_about_target(before + fractions * (after - before)))
        self.segments = segments
        self.board_points = board.board_p_about_target(via)   # (K + 1, 3) the knots
        self.arcs = [np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(s, axis=0),
                                                                     axis=1))])
                     for s in segments]
        self.lengths = np.array([arc[-1] for arc in self.arcs])

    @property
    def length(self) -> float:
        return float(self.lengths.sum())

    def timesteps(self, timesteps: int) -> np.ndarray:
        """The timestep of each knot (K + 1,), by arc length along the curve: strictly
        increasing, the first at least 1, the goal's the last timestep. ValueError if
        there are more knots than timesteps after the start."""
        knots, last = len(self.lengths), timesteps - 1
        if knots > last:
            raise ValueError(f'{knots} waypoints and goal need more than {timesteps} '
                             f'timesteps')
        steps = np.rint(np.cumsum(self.lengths) / max(self.length, 1e-12) * last).astype(int)
        steps[-1] = last
        for k in range(knots):          # at least one timestep after the one before
            steps[k] = max(steps[k], (steps[k - 1] if k else 0) + 1)
        for k in range(knots - 2, -1, -1):  # ... and room for the ones after
            steps[k] = min(steps[k], steps[k + 1] - 1)
        return steps

    def points(self, steps: np.ndarray, timesteps: int) -> np.ndarray:
        """Board points at every timestep (T, 3): knots at their timesteps, evenly spaced
        by arc length along each segment between them."""
        points = np.zeros((timesteps, 3))
        points[0] = self.segments[0][0]
        begin = 0
        for segment, arc, end in zip(self.segments, self.arcs, steps):
            for t in range(begin + 1, end + 1):
                s = (t - begin) / (end - begin) * arc[-1]
                points[t] = [np.interp(s, arc, segment[:, axis]) for axis in range(3)]
            begin = end
        return points
