"""Synthetic episode bags written by the shared BagWriter, with analytic signals."""

import math
from pathlib import Path

import numpy as np
from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from rosbags.typesys import Stores, get_typestore

from belt_common.bags import BagWriter, qos_profiles_yaml

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
T = TYPESTORE.types
# What the recorder stores for a reliable volatile publisher (the text itself is checked
# against Jazzy's in belt_description's test_bags.py).
QOS = qos_profiles_yaml([QoSProfile(
    history=HistoryPolicy.UNKNOWN, depth=0, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE, deadline=Duration(nanoseconds=2 ** 63 - 1),
    lifespan=Duration(nanoseconds=2 ** 63 - 1), liveliness=LivelinessPolicy.AUTOMATIC,
    liveliness_lease_duration=Duration(nanoseconds=2 ** 63 - 1))])
LATCHED_QOS = QOS.replace('durability: volatile', 'durability: transient_local')
START_NS = 1_700_000_000_000_000_000
TARGET_PULLEY = (0.9, -0.1, 0.05)  # m, base_link: the measured target pulley of every episode


def serialize(message, msgtype: str) -> bytes:
    return bytes(TYPESTORE.serialize_cdr(message, msgtype))


def header(stamp_ns: int):
    return T['std_msgs/msg/Header'](T['builtin_interfaces/msg/Time'](
        *divmod(stamp_ns, 1_000_000_000)), 'base_link')


def tool_position(t: float) -> np.ndarray:
    return np.array([0.7 + 0.05 * t, 0.1 * math.sin(t), 0.2 - 0.01 * t * t])


def correction(t: float) -> np.ndarray:
    return np.array([0.0, 0.01 * t, 0.002])


def tool_yaw(t: float) -> float:
    return 0.3 * t  # rad about z


def write_episode(path: Path, *, seconds: float = 2.0, rate: float = 500.0,
                  custom: dict | None = None, flush_every: int = 0) -> BagWriter | None:
    """An episode bag with tool pose, correction, wrench, joint states at `rate` (the
    correction and wrench streams offset by half a period), a latched plan and target
    pulley, and /clock."""
    writer = BagWriter(path, custom_metadata=custom or {'episode.operator': 'scripted'})
    writer.add_metadata('episode', {'episode.path_id': '3', 'episode.seed': '42'})
    writer.add_topic('/planner/path', 'nav_msgs/msg/Path', LATCHED_QOS)
    for topic, msgtype in [('/hybrid_controller/tool_pose', 'geometry_msgs/msg/PoseStamped'),
                           ('/hybrid_controller/correction', 'geometry_msgs/msg/Vector3Stamped'),
                           ('/force_torque_sensor_broadcaster/wrench',
                            'geometry_msgs/msg/WrenchStamped'),
                           ('/joint_states', 'sensor_msgs/msg/JointState'),
                           ('/clock', 'rosgraph_msgs/msg/Clock')]:
        writer.add_topic(topic, msgtype, QOS)
    poses = [T['geometry_msgs/msg/PoseStamped'](header(START_NS), T['geometry_msgs/msg/Pose'](
        T['geometry_msgs/msg/Point'](*tool_position(s)), T['geometry_msgs/msg/Quaternion'](
            0.0, 0.0, 0.0, 1.0))) for s in (0.0, 1.0, 2.0)]
    writer.write('/planner/path', START_NS - 1000,
                 serialize(T['nav_msgs/msg/Path'](header(START_NS), poses), 'nav_msgs/msg/Path'))
    writer.add_topic('/sim/target_pulley', 'geometry_msgs/msg/PoseStamped', LATCHED_QOS)
    pulley = T['geometry_msgs/msg/Pose'](T['geometry_msgs/msg/Point'](*TARGET_PULLEY),
                                         T['geometry_msgs/msg/Quaternion'](0.0, 0.0, 0.0, 1.0))
    writer.write('/sim/target_pulley', START_NS - 500, serialize(
        T['geometry_msgs/msg/PoseStamped'](header(START_NS), pulley),
        'geometry_msgs/msg/PoseStamped'))
    period_ns = int(1e9 / rate)
    for k in range(int(seconds * rate)):
        stamp = START_NS + k * period_ns
        t = k * period_ns * 1e-9
        yaw = tool_yaw(t)
        pose = T['geometry_msgs/msg/Pose'](T['geometry_msgs/msg/Point'](*tool_position(t)),
                                           T['geometry_msgs/msg/Quaternion'](
                                               0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)))
        writer.write('/hybrid_controller/tool_pose', stamp + 50_000, serialize(
            T['geometry_msgs/msg/PoseStamped'](header(stamp), pose),
            'geometry_msgs/msg/PoseStamped'))
        half = stamp + period_ns // 2
        th = t + period_ns * 0.5e-9
        writer.write('/hybrid_controller/correction', half + 50_000, serialize(
            T['geometry_msgs/msg/Vector3Stamped'](header(half), T['geometry_msgs/msg/Vector3'](
                *correction(th))), 'geometry_msgs/msg/Vector3Stamped'))
        wrench = T['geometry_msgs/msg/Wrench'](T['geometry_msgs/msg/Vector3'](th, -th, 10.0),
                                               T['geometry_msgs/msg/Vector3'](0.0, 0.0, 0.5))
        writer.write('/force_torque_sensor_broadcaster/wrench', half + 60_000, serialize(
            T['geometry_msgs/msg/WrenchStamped'](header(half), wrench),
            'geometry_msgs/msg/WrenchStamped'))
        joints = T['sensor_msgs/msg/JointState'](
            header(stamp), ['b', 'a'], np.array([t, 2 * t]), np.zeros(2), np.zeros(2))
        writer.write('/joint_states', stamp + 70_000,
                     serialize(joints, 'sensor_msgs/msg/JointState'))
        writer.write('/clock', stamp + 80_000, serialize(T['rosgraph_msgs/msg/Clock'](
            T['builtin_interfaces/msg/Time'](*divmod(stamp, 1_000_000_000))),
            'rosgraph_msgs/msg/Clock'))
        if flush_every and k % flush_every == flush_every - 1:
            writer.flush()
    if flush_every:
        return writer  # left open: the caller simulates a crash
    writer.close()
    return None
