"""The simulator's state of a step as the CDR bytes of its messages (pure: no node).

/clock, the wrist wrench, the guidance handle's wrench, the belt state and the joint
state, written in place into templates (`belt_common.serialized`), which costs the
physics thread far less than filling rclpy's message objects would.
"""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import Vector3Stamped, WrenchStamped

from belt_common.serialized import ClockWriter, JointStateWriter, StampedWriter


class StepStateWriter:
    """The messages of a step's state, by topic name: 'clock', 'wrench', 'handle', 'belt'
    (with a belt only) and 'joints'."""

    def __init__(self, joint_names: tuple[str, ...] | list[str], tool_frame: str,
                 base_frame: str) -> None:
        self._clock = ClockWriter()
        self._joints = JointStateWriter(joint_names)
        self._wrench = StampedWriter(WrenchStamped, tool_frame)
        self._handle = StampedWriter(WrenchStamped, base_frame)
        self._belt = StampedWriter(Vector3Stamped, '')  # not a vector in space

    def write(self, sim_ns: int, stamp_ns: int, position: np.ndarray, velocity: np.ndarray,
              effort: np.ndarray, wrench: np.ndarray, handle_force: np.ndarray,
              belt: tuple[float, float, float] | None) -> dict[str, bytes]:
        """The state at sim time `sim_ns` (/clock), its other messages stamped `stamp_ns`:
        the joints, the wrist wrench [fx, fy, fz, tx, ty, tz], the handle's force (its
        torque none), and the belt's (elongation, its rate, tension) or None."""
        state = {'clock': self._clock.write(sim_ns),
                 'wrench': self._wrench.write(stamp_ns, wrench),
                 'handle': self._handle.write(stamp_ns,
                                              np.concatenate([handle_force, np.zeros(3)])),
                 'joints': self._joints.write(stamp_ns, position, velocity, effort)}
        if belt is not None:
            state['belt'] = self._belt.write(stamp_ns, belt)
        return state
