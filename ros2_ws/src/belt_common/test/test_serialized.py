"""The CDR fast paths of the loop, the operator and the simulator read and write exactly
what rclpy's serialization does."""

import struct

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped, Vector3Stamped, WrenchStamped
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from belt_common.messages import matrix_to_pose, matrix_to_pose_values, pose_to_matrix
from belt_common.serialized import (
    ClockWriter,
    CommandWriter,
    DecodeError,
    JointStateReader,
    JointStateWriter,
    StampedWriter,
    read_stamped,
)

JOINTS = ('shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint', 'wrist_1_joint',
          'wrist_2_joint', 'wrist_3_joint')


def joint_state(names, positions, frame='', sec=12, nanosec=345, velocity=(), effort=()):
    message = JointState(name=list(names), position=list(positions), velocity=list(velocity),
                         effort=list(effort))
    message.header.frame_id = frame
    message.header.stamp.sec, message.header.stamp.nanosec = sec, nanosec
    return serialize_message(message)


def big_endian_joint_state(names, positions, sec=3, nanosec=4) -> bytes:
    """A JointState as a big-endian CDR writer sends it (rclpy here only writes
    little-endian): field by field, each primitive aligned to its size in the body."""
    body = bytearray()

    def put(fmt, value, size):
        body.extend(b'\0' * (-len(body) % size))
        body.extend(struct.pack('>' + fmt, value))

    def put_string(text):
        put('I', len(text) + 1, 4)
        body.extend(text.encode() + b'\0')

    put('i', sec, 4)
    put('I', nanosec, 4)
    put_string('')
    put('I', len(names), 4)
    for name in names:
        put_string(name)
    put('I', len(positions), 4)
    for value in positions:
        put('d', float(value), 8)
    put('I', 0, 4)  # velocity
    put('I', 0, 4)  # effort
    return b'\x00\x00\x00\x00' + bytes(body)


def test_joint_states_read_like_rclpy_for_any_frame_names_order_and_stamp():
    rng = np.random.default_rng(0)
    reader = JointStateReader(JOINTS)
    for trial in range(200):
        order = rng.permutation(len(JOINTS))
        extra = ['gripper_finger'] if trial % 3 == 0 else []
        names = [JOINTS[i] for i in order] + extra
        positions = rng.normal(size=len(names))
        frame = 'x' * int(rng.integers(0, 9))
        sec, nanosec = int(rng.integers(-5, 2**31 - 1)), int(rng.integers(0, 10**9))
        raw = joint_state(names, positions, frame, sec, nanosec,
                          velocity=rng.normal(size=len(names)) if trial % 2 else ())
        stamp, q = reader.read(raw)
        assert stamp == sec * 10**9 + nanosec
        expected = np.array([positions[names.index(name)] for name in JOINTS])
        np.testing.assert_array_equal(q, expected)


def test_an_arm_at_rest_is_one_whose_every_velocity_is_exactly_zero():
    reader = JointStateReader(JOINTS)
    cases = [((), False), (np.zeros(6), True), (np.r_[np.zeros(5), 1e-300], False),
             (np.r_[1e-9, np.zeros(5)], False), (-np.zeros(6), True)]
    for frame in ('', 'base_link_inertia'):  # the layout learnt, then relearnt
        for velocity, expected in cases:
            raw = joint_state(JOINTS, np.arange(6.0), frame, velocity=velocity)
            reader.read(raw)
            assert reader.at_rest(raw) is expected, (frame, velocity)
    raw = big_endian_joint_state(JOINTS, np.arange(6.0))  # no velocities: not at rest
    reader.read(raw)
    assert reader.at_rest(raw) is False


def test_joint_state_faults_are_named():
    reader = JointStateReader(JOINTS)
    with pytest.raises(DecodeError, match='lacks the robot joints'):
        reader.read(joint_state(JOINTS[:5], np.zeros(5)))
    with pytest.raises(DecodeError, match='5 positions for 6 names'):
        reader.read(joint_state(JOINTS, np.zeros(5)))
    raw = joint_state(JOINTS, np.arange(6.0))
    reader.read(raw)  # learns the layout: the cached path must catch truncation too
    for cut in (len(raw) - 20, 60, 40, 20, 6):  # into the positions, names, frame id
        with pytest.raises(DecodeError):
            reader.read(raw[:cut])
    _, q = reader.read(joint_state(JOINTS, [np.nan] + [0.0] * 5))
    assert np.isnan(q[0])  # values pass as sent: the controller checks them
    # Bytes in another encapsulation go to rclpy, whose failure is a DecodeError too.
    with pytest.raises(DecodeError, match='not a JointState'):
        reader.read(b'\x00\x00' + b'\xff' * 40)


def test_other_encapsulations_are_read_through_rclpy():
    reader = JointStateReader(JOINTS)
    names = list(reversed(JOINTS))
    stamp, q = reader.read(big_endian_joint_state(names, np.arange(6.0), 3, 4))
    assert stamp == 3_000_000_004
    np.testing.assert_array_equal(q, np.arange(6.0)[::-1])
    with pytest.raises(DecodeError, match='lacks the robot joints'):
        reader.read(big_endian_joint_state(names[:5], np.arange(5.0)))


def stamped(message_type, frame: str, stamp_ns: int, values: np.ndarray):
    """A message of `message_type` with `values` set field by field, as a node would."""
    message = message_type()
    message.header.frame_id = frame
    message.header.stamp.sec, message.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    values = list(map(float, values))
    if message_type is WrenchStamped:
        f, t = message.wrench.force, message.wrench.torque
        f.x, f.y, f.z, t.x, t.y, t.z = values
    elif message_type is PoseStamped:
        p, q = message.pose.position, message.pose.orientation
        p.x, p.y, p.z, q.x, q.y, q.z, q.w = values
    else:
        v = message.vector
        v.x, v.y, v.z = values
    return message


@pytest.mark.parametrize('message_type, count', [(WrenchStamped, 6), (PoseStamped, 7),
                                                 (Vector3Stamped, 3)])
def test_stamped_messages_read_like_rclpy(message_type, count):
    rng = np.random.default_rng(count)
    for frame in ('', 'tool0', 'base_link', 'a' * 13):
        for stamp_ns in (0, 7_999_999_999, -1):
            values = rng.normal(size=count) * 50
            message = stamped(message_type, frame, stamp_ns, values)
            stamp, read_frame, read = read_stamped(serialize_message(message), message_type)
            assert (stamp, read_frame) == (stamp_ns, frame)
            np.testing.assert_array_equal(read, values)
    with pytest.raises(DecodeError, match='ends inside its values'):
        read_stamped(serialize_message(message_type())[:30], message_type)
    with pytest.raises(DecodeError, match=f'not a {message_type.__name__}'):
        read_stamped(b'\x00\x00' + b'\xff' * 40, message_type)


def test_commands_deserialize_to_the_values_written():
    writer = CommandWriter(6)
    for values in (np.zeros(6), np.array([0.1, -2.0, 3.5, np.pi, -1e-9, 6.0])):
        message = deserialize_message(writer.write(values), Float64MultiArray)
        np.testing.assert_array_equal(np.array(message.data), values)
        assert len(message.layout.dim) == 0
    with pytest.raises(ValueError, match='6 values'):
        writer.write(np.zeros(5))


def test_stamped_writers_deserialize_to_the_stamps_frames_and_values_written():
    transform = np.eye(4)
    transform[:3, :3] = Rotation.from_euler('xyz', [0.3, -1.2, 2.9]).as_matrix()
    transform[:3, 3] = [0.61, -0.24, 0.375]
    for frame in ('base', 'base_link_inertia', ''):
        poses, vectors = StampedWriter(PoseStamped, frame), StampedWriter(Vector3Stamped, frame)
        for stamp_ns in (0, 2_000_000, 7_999_999_999):
            pose = deserialize_message(poses.write(stamp_ns, matrix_to_pose_values(transform)),
                                       PoseStamped)
            assert (pose.header.frame_id, pose.header.stamp.sec, pose.header.stamp.nanosec) == \
                (frame, *divmod(stamp_ns, 1_000_000_000))
            # The numbers rclpy's message object carries, through the bytes unchanged.
            assert pose.pose == matrix_to_pose(transform)
            np.testing.assert_allclose(pose_to_matrix(pose.pose), transform, atol=1e-15)
            vector = deserialize_message(vectors.write(stamp_ns, np.array([1e-3, -2.5, 0.0])),
                                         Vector3Stamped)
            assert vector.header.frame_id == frame
            assert vector.header.stamp.sec * 1_000_000_000 + vector.header.stamp.nanosec == \
                stamp_ns
            assert [vector.vector.x, vector.vector.y, vector.vector.z] == [1e-3, -2.5, 0.0]
    wrenches = StampedWriter(WrenchStamped, 'base_link')
    push = np.array([3.5, -0.25, 12.0, 0.0, 0.0, 0.0])
    assert deserialize_message(wrenches.write(1_010_000_000, push), WrenchStamped) == \
        stamped(WrenchStamped, 'base_link', 1_010_000_000, push)
    # A stamp before the epoch, as builtin_interfaces/Time has it (and rclpy's messages).
    vector = deserialize_message(StampedWriter(Vector3Stamped, 'base').write(-1, np.zeros(3)),
                                 Vector3Stamped)
    assert (vector.header.stamp.sec, vector.header.stamp.nanosec) == (-1, 999_999_999)
    with pytest.raises(ValueError, match='3 values'):
        StampedWriter(Vector3Stamped, 'base').write(0, np.zeros(7))
    with pytest.raises(struct.error):  # past int32 seconds: refused, as rclpy's field is
        StampedWriter(PoseStamped, 'base').write(2 ** 31 * 1_000_000_000, np.zeros(7))


def test_joint_states_and_clocks_deserialize_to_what_was_written():
    rng = np.random.default_rng(4)
    writer, clocks = JointStateWriter(JOINTS), ClockWriter()
    for stamp_ns in (0, 2_000_000, 12_036_000_000, 7_999_999_999):
        position, velocity, effort = rng.normal(size=(3, 6))
        expected = JointState(name=list(JOINTS), position=list(position),
                              velocity=list(velocity), effort=list(effort))
        expected.header.stamp.sec, expected.header.stamp.nanosec = divmod(stamp_ns, 10 ** 9)
        raw = writer.write(stamp_ns, position, velocity, effort)
        # The same message, in as many bytes as rclpy's (CDR leaves the padding's content
        # to the writer: compared through rclpy, not byte for byte).
        assert deserialize_message(raw, JointState) == expected
        assert len(raw) == len(serialize_message(expected))
        clock = Clock()
        clock.clock.sec, clock.clock.nanosec = divmod(stamp_ns, 10 ** 9)
        assert deserialize_message(clocks.write(stamp_ns), Clock) == clock
        assert len(clocks.write(stamp_ns)) == len(serialize_message(clock))
    # What the loop's reader makes of it: the stamp, the positions, at rest or not.
    reader = JointStateReader(JOINTS)
    stamp, q = reader.read(writer.write(4_000_000, np.arange(6.0), np.zeros(6), np.ones(6)))
    assert stamp == 4_000_000 and np.array_equal(q, np.arange(6.0))
    assert reader.at_rest(writer.write(4_000_000, np.arange(6.0), np.zeros(6), np.ones(6)))
    assert not reader.at_rest(writer.write(4_000_000, np.arange(6.0), np.ones(6), np.ones(6)))
    with pytest.raises(ValueError, match='18 values'):
        writer.write(0, np.zeros(6), np.zeros(6), np.zeros(5))
