"""The planner's simple belt model: loop length from the gripper point, Hunt-Crossley force.

Geometry (board frame, pulley axes along z). The belt's centre line runs on each pulley's
pitch circle (groove root radius plus half the belt thickness) in that pulley's groove
plane. The gripper holds one point G of the loop. Seen along the axes, the taut loop is
the boundary of the convex hull of G and the pitch circles it encloses: tangent lines
plus arcs. Its perimeter is computed exactly from the support function
`h(theta) = max_i (c_i . n(theta) + r_i)` (Cauchy: perimeter = integral of h over the
circle of directions); G contributes on the arc of directions where it is the extreme
point, and the perimeter's gradient in G is `integral n(theta)` over that arc. The two
straight segments that end at G are lengthened to 3D, `sqrt(l^2 + h^2)` with h the
height of G above the groove plane of the pulley the segment comes from.

Two loops: `free` (on the pulley the belt is looped on, through G) and `wrapped` (around
both pulleys, through G). The belt counts as wrapping the target pulley as G goes past
it (beyond its axis, away from the other pulley) and down below its upper flange; a
smoothstep in each of those two coordinates blends the free loop into the wrapped one,
so the length is continuously differentiable. Elongation `d = L - L0`; the Hunt-Crossley
force `F = k d^beta + lambda d^beta d_dot` is zero when slack and never negative.

Everything is vectorised over N gripper points; no rclpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from belt_description.task_board import TaskBoard

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class HuntCrossley:
    """F = k d^beta + lambda d^beta d_dot for d > 0, else 0; clamped to F >= 0."""
    k: float       # N / m^beta
    beta: float    # dimensionless
    lam: float     # N s / m^(beta+1); the damping adds lambda/k * d_dot to the elastic part

    def __post_init__(self) -> None:
        for name in ('k', 'beta', 'lam'):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f'Hunt-Crossley {name} must be finite')
        if self.k <= 0.0 or self.beta <= 0.0:
            raise ValueError(f'Hunt-Crossley k and beta must be positive, got k={self.k}, '
                             f'beta={self.beta}')

    def force(self, d: np.ndarray, d_dot: np.ndarray | float = 0.0) -> np.ndarray:
        d = np.asarray(d, dtype=float)
        stretched = np.maximum(d, 0.0) ** self.beta
        return np.maximum(stretched * (self.k + self.lam * np.asarray(d_dot)), 0.0)

    def force_derivatives(self, d: np.ndarray, d_dot: np.ndarray
                          ) -> tuple[np.ndarray, np.ndarray]:
        """dF/dd and dF/dd_dot (zero where slack or clamped)."""
        d, d_dot = np.asarray(d, dtype=float), np.asarray(d_dot, dtype=float)
        tension = d > 0.0
        safe_d = np.where(tension, d, 1.0)
        gain = self.k + self.lam * d_dot
        active = tension & (gain > 0.0)
        dF_dd = np.where(active, self.beta * safe_d ** (self.beta - 1.0) * gain, 0.0)
        dF_ddot = np.where(active, self.lam * safe_d ** self.beta, 0.0)
        return dF_dd, dF_ddot

    def elongation_for_force(self, force: float) -> float:
        """Quasi-static elongation at which the belt pulls with `force`."""
        return (max(force, 0.0) / self.k) ** (1.0 / self.beta)


@dataclass(frozen=True)
class BeltState:
    """The model's output for N gripper points."""
    length: np.ndarray        # (N,) m, loop centre-line length
    elongation: np.ndarray    # (N,) m, length minus rest length (negative: slack)
    gradient: np.ndarray      # (N, 3) dL/dG in the robot base frame
    wrap: np.ndarray          # (N,) 0 = free loop, 1 = wrapped round the target pulley


def _smoothstep(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """3x^2 - 2x^3 on [0, 1] (clamped) and its derivative."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x), 6.0 * x * (1.0 - x)


def _wrap_angle(angle: np.ndarray) -> np.ndarray:
    return np.mod(angle, TWO_PI)


class _DiscHull:
    """Convex hull of one or two pitch circles; adds a point G and measures the loop."""

    def __init__(self, centers: np.ndarray, radii: np.ndarray, groove_z: np.ndarray) -> None:
        self.centers = np.asarray(centers, dtype=float).reshape(-1, 2)
        self.radii = np.asarray(radii, dtype=float).reshape(-1)
        self.groove_z = np.asarray(groove_z, dtype=float).reshape(-1)
        if len(self.radii) == 1:
            self.perimeter = TWO_PI * self.radii[0]
            self.first_cone = None
        else:
            # Normal cone of disc 0 in the hull of both: directions where its support wins.
            delta = self.centers[0] - self.centers[1]
            distance = float(np.linalg.norm(delta))
            half = math.acos((self.radii[1] - self.radii[0]) / distance)
            mid = math.atan2(delta[1], delta[0])
            self.first_cone = (mid - half, 2.0 * half)  # start, width
            r0, r1 = self.radii
            straight = math.sqrt(distance ** 2 - (r0 - r1) ** 2)
            self.perimeter = 2.0 * straight + r0 * 2.0 * half + r1 * (TWO_PI - 2.0 * half)

    @staticmethod
    def _disc_integral(center: np.ndarray, radius: float, start: np.ndarray,
                       width: np.ndarray) -> np.ndarray:
        """Integral of c . n(theta) + r over [start, start + width]."""
        end = start + width
        return (center[0] * (np.sin(end) - np.sin(start))
                - center[1] * (np.cos(end) - np.cos(start)) + radius * width)

    def _hull_support_integral(self, start: np.ndarray, width: np.ndarray) -> np.ndarray:
        """Integral of the discs' hull support function over [start, start + width]."""
        if self.first_cone is None:
            return self._disc_integral(self.centers[0], self.radii[0], start, width)
        total = self._disc_integral(self.centers[1], self.radii[1], start, width)
        cone_start, cone_width = self.first_cone
        # Where the interval overlaps disc 0's cone, disc 0's support replaces disc 1's.
        offset = _wrap_angle(cone_start - start)
        for shift in (offset - TWO_PI, offset):
            lo = np.maximum(shift, 0.0)
            hi = np.minimum(shift + cone_width, width)
            overlap = np.maximum(hi - lo, 0.0)
            total += (self._disc_integral(self.centers[0], self.radii[0], start + lo, overlap)
                      - self._disc_integral(self.centers[1], self.radii[1], start + lo, overlap))
        return total

    def loop(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Loop length through each board-frame point (N, 3) and its gradient (N, 3)."""
        g = points[:, :2]
        n = len(points)
        reference = np.arctan2(g[:, 1] - self.centers[:, 1].mean(),
                               g[:, 0] - self.centers[:, 0].mean())
        lower = np.full(n, -np.inf)
        upper = np.full(n, np.inf)
        lower_disc = np.zeros(n, dtype=int)
        upper_disc = np.zeros(n, dtype=int)
        outside = np.ones(n, dtype=bool)
        for index, (center, radius) in enumerate(zip(self.centers, self.radii)):
            offset = g - center
            distance = np.linalg.norm(offset, axis=1)
            outside &= distance > radius
            ratio = np.clip(radius / np.maximum(distance, 1e-12), 0.0, 1.0)
            half = np.arccos(ratio)
            # Direction of G seen from this disc, unwrapped next to the reference angle.
            direction = np.arctan2(offset[:, 1], offset[:, 0])
            direction = reference + np.mod(direction - reference + math.pi, TWO_PI) - math.pi
            lo, hi = direction - half, direction + half
            take_lo, take_hi = lo > lower, hi < upper
            lower, lower_disc = np.where(take_lo, lo, lower), np.where(take_lo, index, lower_disc)
            upper, upper_disc = np.where(take_hi, hi, upper), np.where(take_hi, index, upper_disc)
        vertex = outside & (upper > lower)  # G is a corner of the hull
        width = np.where(vertex, upper - lower, 0.0)
        start = np.where(vertex, lower, 0.0)
        gain = (g[:, 0] * (np.sin(start + width) - np.sin(start))
                - g[:, 1] * (np.cos(start + width) - np.cos(start))
                - self._hull_support_integral(start, width))
        length = self.perimeter + np.where(vertex, gain, 0.0)
        gradient = np.zeros((n, 3))
        gradient[:, 0] = np.sin(start + width) - np.sin(start)
        gradient[:, 1] = np.cos(start) - np.cos(start + width)
        # The two straight segments ending at G climb to its height above their groove.
        for disc in (lower_disc, upper_disc):
            offset = g - self.centers[disc]
            planar = np.sqrt(np.maximum(np.sum(offset ** 2, axis=1)
                                        - self.radii[disc] ** 2, 1e-18))
            height = points[:, 2] - self.groove_z[disc]
            spatial = np.sqrt(planar ** 2 + height ** 2)
            length += np.where(vertex, spatial - planar, 0.0)
            gradient[:, :2] += ((planar / spatial - 1.0) / planar)[:, None] * offset
            gradient[:, 2] += height / spatial
        gradient[~vertex] = 0.0
        return length, gradient


class BeltModel:
    """Loop length and elongation of the belt held at the gripper, for the task board."""

    def __init__(self, board: TaskBoard, rest_length: float | None = None) -> None:
        self.board = board
        self.rest_length = board.belt.loop_length if rest_length is None else rest_length
        start, target = board.start_pulley, board.target_pulley
        belt_radius = 0.5 * board.belt.cross_section_diameter
        self._free = _DiscHull(start.board_p_center[:2], [start.pitch_radius],
                               [start.groove_height])
        self._wrapped = _DiscHull(
            np.array([start.board_p_center[:2], target.board_p_center[:2]]),
            [start.pitch_radius, target.pitch_radius],
            [start.groove_height, target.groove_height])
        self.seated_length = self._wrapped.perimeter
        outward = target.board_p_center[:2] - start.board_p_center[:2]
        self._outward = outward / np.linalg.norm(outward)
        self._target_center = target.board_p_center[:2]
        self._target_radius = target.pitch_radius
        self._target_groove_z = target.groove_height
        # The belt drops into the target groove between clearing the upper flange (belt
        # centre above the flange top) and sitting in the groove (centre below its lip).
        self._wrap_high = 0.5 * target.groove_width + target.flange_thickness + belt_radius
        self._wrap_low = max(0.5 * target.groove_width - belt_radius, 0.0)
        self._board_R_base = board.base_T_board[:3, :3].T
        self._board_p_base = -self._board_R_base @ board.base_T_board[:3, 3]

    def to_board(self, base_p: np.ndarray) -> np.ndarray:
        return np.asarray(base_p, dtype=float) @ self._board_R_base.T + self._board_p_base

    def state(self, base_p_gripper: np.ndarray) -> BeltState:
        """Belt state for gripper points (N, 3) in the robot base frame."""
        base_p = np.atleast_2d(np.asarray(base_p_gripper, dtype=float))
        if base_p.shape[1] != 3 or not np.all(np.isfinite(base_p)):
            raise ValueError(f'gripper points must be finite (N, 3), got shape {base_p.shape}')
        points = self.to_board(base_p)
        free_length, free_gradient = self._free.loop(points)
        wrapped_length, wrapped_gradient = self._wrapped.loop(points)
        beyond = (points[:, :2] - self._target_center) @ self._outward
        w_beyond, dw_beyond = _smoothstep(beyond / self._target_radius)
        height = points[:, 2] - self._target_groove_z
        span = self._wrap_high - self._wrap_low
        w_low, dw_low = _smoothstep((height - self._wrap_low) / span)
        w_down, dw_down = 1.0 - w_low, -dw_low / span
        wrap = w_beyond * w_down
        dwrap = np.zeros_like(points)
        dwrap[:, :2] = (dw_beyond * w_down / self._target_radius)[:, None] * self._outward
        dwrap[:, 2] = w_beyond * dw_down
        extra = wrapped_length - free_length
        length = free_length + wrap * extra
        board_gradient = (free_gradient + wrap[:, None] * (wrapped_gradient - free_gradient)
                          + extra[:, None] * dwrap)
        return BeltState(length=length, elongation=length - self.rest_length,
                         gradient=board_gradient @ self._board_R_base, wrap=wrap)
