"""Safety checks of one control cycle (pure: no rclpy).

Any failed check makes the controller hold: it keeps commanding where it is and says why.
Checks, in order: the joint state is present, finite, of the right size and fresh; the
wrench is present, finite, of the right size and fresh; the compensated wrench is inside
its limits; the reference does not jump (at start, away from the tool; while following,
from one cycle to the next).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class SafetyLimits:
    # The belt alone pulls up to the planner's band (35 N) and a person adds up to about
    # 30 N, so the force limit sits above their sum; torques scale with the 0.15 m lever.
    wrench_limit: np.ndarray = field(
        default_factory=lambda: np.array([80.0, 80.0, 80.0, 8.0, 8.0, 8.0]))
    joint_state_timeout: float = 0.010   # s
    wrench_timeout: float = 0.010        # s
    max_reference_jump: float = 0.010    # m, start offset or per-cycle step of the reference

    def __post_init__(self) -> None:
        limit = np.asarray(self.wrench_limit, dtype=float)
        if limit.shape != (6,) or not np.all(np.isfinite(limit)) or np.any(limit <= 0.0):
            raise ValueError(f'wrench_limit must be 6 positive numbers, got {self.wrench_limit}')
        object.__setattr__(self, 'wrench_limit', limit)
        for name in ('joint_state_timeout', 'wrench_timeout', 'max_reference_jump'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'{name} must be positive, got {value}')


def vector_problem(name: str, values, size: int) -> str | None:
    """Why `values` is not a finite vector of `size` numbers, or None."""
    if values is None:
        return f'no {name} received'
    array = np.asarray(values, dtype=float)
    if array.shape != (size,):
        return f'{name} has {array.size} values, expected {size}'
    if not np.isfinite(array).all():  # (the method: np.all costs twice as much per cycle)
        return f'{name} holds NaN or infinite values'
    return None


class SafetyMonitor:
    def __init__(self, limits: SafetyLimits, dof: int = 6) -> None:
        self.limits = limits
        self.dof = dof

    def check_inputs(self, now: float, joint_positions, joint_stamp: float | None,
                     wrench, wrench_stamp: float | None,
                     require_wrench: bool = True) -> str | None:
        """The reason to hold because of the sensor inputs, or None. Times in seconds."""
        problem = vector_problem('joint state', joint_positions, self.dof)
        if problem is None and require_wrench:
            problem = vector_problem('wrench', wrench, 6)
        return problem or self.check_ages(now, joint_stamp, wrench_stamp, require_wrench)

    def check_ages(self, now: float, joint_stamp: float | None, wrench_stamp: float | None,
                   require_wrench: bool = True) -> str | None:
        """The reason to hold because an input is missing or stale, or None (a stamp is
        None until its input first arrives)."""
        problem = staleness('joint state', joint_stamp, now, self.limits.joint_state_timeout)
        if problem is not None or not require_wrench:
            return problem
        return staleness('wrench', wrench_stamp, now, self.limits.wrench_timeout)

    def check_wrench(self, external_wrench: np.ndarray) -> str | None:
        if (np.abs(external_wrench) > self.limits.wrench_limit).any():  # every cycle: cheap
            axis = int(np.argmax(np.abs(external_wrench) - self.limits.wrench_limit))
            names = ('force x', 'force y', 'force z', 'torque x', 'torque y', 'torque z')
            unit = 'N' if axis < 3 else 'N m'
            return (f'{names[axis]} {external_wrench[axis]:.1f} {unit} beyond the limit '
                    f'{self.limits.wrench_limit[axis]:.1f} {unit}')
        return None

    def check_reference_step(self, previous: np.ndarray | None, current: np.ndarray,
                             what: str = 'reference') -> str | None:
        """A reference position that moved more than the jump limit since `previous`."""
        if previous is None:
            return None
        step = math.dist(current, previous)
        if step > self.limits.max_reference_jump:
            return (f'{what} jumps {step * 1000:.1f} mm (limit '
                    f'{self.limits.max_reference_jump * 1000:.0f} mm)')
        return None


def staleness(what: str, stamp: float | None, now: float, limit: float) -> str | None:
    """Why an input stamped `stamp` (None: never received) is too old at `now`, or None."""
    if stamp is None:
        return f'no {what} received'
    age = now - stamp
    if age > limit:
        return f'{what} is {age * 1000:.1f} ms old (limit {limit * 1000:.0f} ms)'
    return None
