"""500 Hz messages straight from and to their CDR bytes: the control loop's, the simulated
operator's and the simulator's.

The loop takes `/joint_states` and the wrist wrench as serialized messages, and publishes
its joint command, tool pose and correction from serialized templates; the operator takes
the tool pose, the correction and the belt state so, and publishes its push and intended
correction so (hybrid_controller's simulated_operator.py); the simulator publishes each step's
/clock, joint state, wrenches and belt state so (sim_bridge's sim.py). rclpy's conversion
between CDR and Python message objects builds a Python object per field, each set through
a checking property, which at 500 Hz is a large share of a control cycle; reading the few
numbers a node needs with `numpy` costs a few microseconds.

Only what the nodes read is decoded: the header stamp, the joint names and positions of
a `sensor_msgs/JointState`; the header and the numbers after it of a WrenchStamped, a
PoseStamped or a Vector3Stamped (`read_stamped`). The
layout is plain CDR (XCDR1) as ROS 2 middlewares write it: a 4-byte encapsulation
header, then the fields with each primitive aligned to its size from the end of that
header. Messages in any other encapsulation (big-endian, say) are decoded by rclpy
instead, so every valid message is read, only slower. `test/test_serialized.py` checks
both against rclpy's own serialization.
"""

from __future__ import annotations

import struct
from collections.abc import Callable

import numpy as np
from geometry_msgs.msg import PoseStamped, Vector3Stamped, WrenchStamped
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Header

from belt_common.messages import time_to_nanoseconds

CDR_LITTLE_ENDIAN = b'\x00\x01'  # the encapsulation identifier of plain little-endian CDR
HEADER = 4                       # encapsulation bytes before the aligned body
_UINT32 = np.dtype('<u4')
_FLOAT64 = np.dtype('<f8')


class DecodeError(ValueError):
    """A message too short or inconsistent for its type."""


def _uint32(raw: bytes, offset: int) -> int:
    if offset + 4 > len(raw):
        raise DecodeError(f'message ends at byte {len(raw)}, inside a field at {offset}')
    return int.from_bytes(raw[offset:offset + 4], 'little')


def _align(offset: int, size: int) -> int:
    """`offset` (absolute) moved up to the next multiple of `size` within the body."""
    return HEADER + -(-(offset - HEADER) // size) * size


def _skip_string(raw: bytes, offset: int) -> int:
    """The offset after the CDR string at `offset` (length with its NUL, then the bytes)."""
    offset = _align(offset, 4)
    return offset + 4 + _uint32(raw, offset)


def _deserialized(raw: bytes, message_type: type):
    """rclpy's message object of a message in another encapsulation; DecodeError when the
    bytes are none (rclpy raises a RuntimeError)."""
    try:
        return deserialize_message(raw, message_type)
    except RuntimeError as error:
        raise DecodeError(f'not a {message_type.__name__}: {error}') from error


def _stamp_ns(raw: bytes) -> int:
    """The header stamp (builtin_interfaces/Time: int32 sec, uint32 nanosec) in ns."""
    sec = int.from_bytes(raw[HEADER:HEADER + 4], 'little', signed=True)
    return sec * 1_000_000_000 + int.from_bytes(raw[HEADER + 4:HEADER + 8], 'little')


def _joint_names(raw: bytes) -> tuple[list[str], int]:
    """A serialized JointState's joint names, and the offset after them."""
    offset = _skip_string(raw, HEADER + 8)  # the frame id
    offset = _align(offset, 4)
    name_count = _uint32(raw, offset)
    if name_count > len(raw):
        raise DecodeError(f'joint state claims {name_count} names in {len(raw)} bytes')
    offset += 4
    names = []
    for _ in range(name_count):
        offset = _align(offset, 4)
        length = _uint32(raw, offset)
        names.append(raw[offset + 4:offset + 3 + length].decode('utf-8', 'replace'))
        offset += 4 + length
    return names, offset


def _float64_sequence(raw: bytes, offset: int) -> tuple[int, int, int]:
    """(offset after its count, offset of the values, their count) of the float64 sequence
    at `offset`."""
    offset = _align(offset, 4)
    return offset + 4, _align(offset + 4, 8), _uint32(raw, offset)


class JointStateReader:
    """Stamps and positions of `joint_names` from serialized `sensor_msgs/JointState`s.

    A driver sends the same names every time: the bytes from the frame id to the count of
    positions are remembered with the order that maps the positions onto `joint_names`,
    and a message whose bytes there match is read with one `numpy.frombuffer`.
    """

    def __init__(self, joint_names: tuple[str, ...] | list[str]) -> None:
        self.joint_names = tuple(joint_names)
        # (bytes from the frame id to the position count, offset of the positions, their
        # count, the message's index of each joint)
        self._layout: tuple[bytes, int, int, np.ndarray] | None = None

    def read(self, raw: bytes) -> tuple[int, np.ndarray]:
        """(header stamp in ns, positions in `joint_names` order).

        Raises DecodeError (a ValueError) when the message is malformed or lacks a joint;
        the positions are returned as sent, NaN included: checking them is the caller's.
        """
        if raw[:2] != CDR_LITTLE_ENDIAN:
            return self._read_message(_deserialized(raw, JointState))
        layout = self._layout
        if layout is None or raw[HEADER + 8:HEADER + 8 + len(layout[0])] != layout[0]:
            layout = self._layout = self._learn_layout(raw)
        _, offset, count, order = layout
        if offset + 8 * count > len(raw):
            raise DecodeError(f'joint state of {len(raw)} bytes ends inside its positions')
        positions = np.frombuffer(raw, _FLOAT64, count, offset)
        return _stamp_ns(raw), positions[order]

    def at_rest(self, raw: bytes) -> bool:
        """Whether the joint state read last reports every velocity exactly zero: an arm
        placed where it is (a simulator's reset), not one servoed there, whose encoders
        always show a little motion. False without velocities."""
        if raw[:2] != CDR_LITTLE_ENDIAN or self._layout is None:
            velocity = _deserialized(raw, JointState).velocity
            return len(velocity) > 0 and not np.any(np.asarray(velocity))
        _, offset, count, _ = self._layout
        offset = _align(offset + 8 * count, 4)
        if offset + 4 > len(raw) or _uint32(raw, offset) != count or count == 0:
            return False
        offset = _align(offset + 4, 8)
        if offset + 8 * count > len(raw):
            return False
        return not np.any(np.frombuffer(raw, _FLOAT64, count, offset))

    def _learn_layout(self, raw: bytes) -> tuple[bytes, int, int, np.ndarray]:
        names, offset = _joint_names(raw)
        order = self._order(names)
        counted, positions, count = _float64_sequence(raw, offset)
        if count != len(names):
            raise DecodeError(f'joint state has {count} positions for {len(names)} names')
        # (Up to the count: the padding after it is the writer's, not part of the layout.)
        return raw[HEADER + 8:counted], positions, count, order

    def _order(self, names: list[str]) -> np.ndarray:
        missing = [name for name in self.joint_names if name not in names]
        if missing:
            raise DecodeError(f'joint state lacks the robot joints {missing}')
        return np.array([names.index(name) for name in self.joint_names])

    def _read_message(self, message: JointState) -> tuple[int, np.ndarray]:
        order = self._order(list(message.name))
        if len(message.position) != len(message.name):
            raise DecodeError(f'joint state has {len(message.position)} positions for '
                              f'{len(message.name)} names')
        stamp = message.header.stamp
        return (stamp.sec * 1_000_000_000 + stamp.nanosec,
                np.asarray(message.position, dtype=float)[order])


def wrench_values(message: WrenchStamped) -> list[float]:
    f, t = message.wrench.force, message.wrench.torque
    return [f.x, f.y, f.z, t.x, t.y, t.z]


def pose_values(message: PoseStamped) -> list[float]:
    p, q = message.pose.position, message.pose.orientation
    return [p.x, p.y, p.z, q.x, q.y, q.z, q.w]


def vector_values(message: Vector3Stamped) -> list[float]:
    return [message.vector.x, message.vector.y, message.vector.z]


# Stamped messages whose body after the std_msgs/Header is float64s only: their count and
# how to read them from the message.
STAMPED_VALUES = {WrenchStamped: (6, wrench_values), PoseStamped: (7, pose_values),
                  Vector3Stamped: (3, vector_values)}


def read_stamped(raw: bytes, message_type: type) -> tuple[int, str, np.ndarray]:
    """(header stamp in ns, frame id, the float64s after the header) of a serialized
    message of one of the STAMPED_VALUES types: a WrenchStamped's [fx, fy, fz, tx, ty, tz],
    a PoseStamped's [x, y, z, qx, qy, qz, qw], a Vector3Stamped's [x, y, z]."""
    count, values = STAMPED_VALUES[message_type]
    if raw[:2] != CDR_LITTLE_ENDIAN:
        message = _deserialized(raw, message_type)
        return (time_to_nanoseconds(message.header.stamp), message.header.frame_id,
                np.array(values(message), dtype=float))
    frame_start = HEADER + 12
    frame_end = _skip_string(raw, HEADER + 8)
    offset = _align(frame_end, 8)
    if offset + 8 * count > len(raw):
        raise DecodeError(f'{message_type.__name__} of {len(raw)} bytes ends inside its values')
    frame = raw[frame_start:frame_end - 1].decode('utf-8', 'replace')
    return _stamp_ns(raw), frame, np.frombuffer(raw, _FLOAT64, count, offset).copy()


class _ValuesTemplate:
    """Serialized messages of one type from the bytes rclpy serializes for `message`, with
    its float64 runs (`spans`: the byte offset and count of each, in the template) and its
    stamp (where `stamp_of` reads it from a message object; None: unstamped) overwritten in
    place. Its strings and sequences never change length, so neither does the layout; the
    constructor checks it by reading a written probe back through rclpy (`values` reads the
    float64s, in the order of the runs, from the message object)."""

    def __init__(self, message, spans: Callable[[bytes], list[tuple[int, int]]],
                 values: Callable, stamp_of: Callable | None) -> None:
        self._type, self._stamp_of = type(message), stamp_of
        self._template = bytearray(serialize_message(message))
        self._spans = spans(bytes(self._template))
        self.count = sum(count for _, count in self._spans)
        probe, probe_ns = np.arange(1.0, self.count + 1.0), 12_345_678_901
        decoded = deserialize_message(self._write(probe, probe_ns), self._type)
        if not np.array_equal(values(decoded), probe) or (
                stamp_of is not None and time_to_nanoseconds(stamp_of(decoded)) != probe_ns):
            raise RuntimeError(f'unexpected CDR layout of {self._type.__name__}')

    def _write(self, values, stamp_ns: int | None = None) -> bytes:
        values = np.asarray(values, dtype=_FLOAT64)
        if values.shape != (self.count,):
            raise ValueError(f'a {self._type.__name__} takes {self.count} values, got shape '
                             f'{values.shape}')
        if self._stamp_of is not None:
            struct.pack_into('<iI', self._template, HEADER, *divmod(stamp_ns, 1_000_000_000))
        taken = 0
        for offset, count in self._spans:
            self._template[offset:offset + 8 * count] = values[taken:taken + count].tobytes()
            taken += count
        return bytes(self._template)


def _last(count: int) -> Callable[[bytes], list[tuple[int, int]]]:
    """The spans of a message whose last 8 * `count` bytes are its float64s."""
    return lambda raw: [(len(raw) - 8 * count, count)]


def _header_stamp(message):
    return message.header.stamp


class CommandWriter(_ValuesTemplate):
    """Serialized `std_msgs/Float64MultiArray` commands of `size` values (no dimensions)."""

    def __init__(self, size: int) -> None:
        super().__init__(Float64MultiArray(data=[0.0] * size), _last(size),
                         lambda message: list(message.data), stamp_of=None)

    def write(self, values: np.ndarray) -> bytes:
        return self._write(values)


class StampedWriter(_ValuesTemplate):
    """Serialized messages of a STAMPED_VALUES type in frame `frame_id`: a PoseStamped's
    position x y z, orientation x y z w (messages.matrix_to_pose_values), a
    Vector3Stamped's x y z, a WrenchStamped's [fx, fy, fz, tx, ty, tz]."""

    def __init__(self, message_type: type, frame_id: str) -> None:
        count, values = STAMPED_VALUES[message_type]
        super().__init__(message_type(header=Header(frame_id=frame_id)), _last(count), values,
                         stamp_of=_header_stamp)

    def write(self, stamp_ns: int, values: np.ndarray) -> bytes:
        return self._write(values, stamp_ns)


def _joint_state_spans(raw: bytes) -> list[tuple[int, int]]:
    """The position, velocity and effort sequences of a serialized JointState."""
    _, offset = _joint_names(raw)
    spans = []
    for _ in range(3):
        _, values, count = _float64_sequence(raw, offset)
        spans.append((values, count))
        offset = values + 8 * count
    return spans


class JointStateWriter(_ValuesTemplate):
    """Serialized `sensor_msgs/JointState`s of `joint_names` (frame id empty), with a
    position, velocity and effort for each joint."""

    def __init__(self, joint_names: tuple[str, ...] | list[str]) -> None:
        zeros = [0.0] * len(joint_names)
        super().__init__(
            JointState(name=list(joint_names), position=zeros, velocity=zeros, effort=zeros),
            _joint_state_spans,
            lambda message: [*message.position, *message.velocity, *message.effort],
            stamp_of=_header_stamp)

    def write(self, stamp_ns: int, position: np.ndarray, velocity: np.ndarray,
              effort: np.ndarray) -> bytes:
        return self._write(np.concatenate([position, velocity, effort]), stamp_ns)


class ClockWriter(_ValuesTemplate):
    """Serialized `rosgraph_msgs/Clock`s."""

    def __init__(self) -> None:
        super().__init__(Clock(), lambda raw: [], lambda message: [],
                         stamp_of=lambda message: message.clock)

    def write(self, stamp_ns: int) -> bytes:
        return self._write((), stamp_ns)
