"""Conversions between ROS messages and the project's numpy types (no rclpy)."""

from __future__ import annotations

import importlib

import numpy as np
import pinocchio as pin
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Pose, PoseStamped
from nav_msgs.msg import Path
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from belt_common.joint_path import JointPath

# Rotations through Pinocchio's quaternions: a tenth of scipy's Rotation's cost (the tool
# pose's runs at 500 Hz), and scipy's took a third of a second to import in every node, so
# of each cell's start.

def quaternion_to_rotation(quaternion_xyzw) -> np.ndarray:
    """The rotation matrix of a quaternion (x, y, z, w), normalized first; ValueError for one
    that has no direction (zero, or not finite)."""
    x, y, z, w = quaternion = np.asarray(quaternion_xyzw, dtype=float)
    norm = float(np.linalg.norm(quaternion))
    if not np.isfinite(norm) or norm == 0.0:
        raise ValueError(f'quaternion {quaternion.tolist()} cannot be normalized')
    return pin.Quaternion(w / norm, x / norm, y / norm, z / norm).toRotationMatrix()


def rotation_to_quaternion(rotation: np.ndarray) -> np.ndarray:
    """The unit quaternion (x, y, z, w) of a rotation matrix."""
    return pin.Quaternion(np.asarray(rotation, dtype=float)).coeffs().copy()


def pose_to_matrix(pose: Pose) -> np.ndarray:
    """The 4x4 transform of a pose (its quaternion normalized; ValueError for one that
    cannot be)."""
    q = pose.orientation
    transform = np.eye(4)
    transform[:3, :3] = quaternion_to_rotation([q.x, q.y, q.z, q.w])
    transform[:3, 3] = [pose.position.x, pose.position.y, pose.position.z]
    return transform


def matrix_to_pose_values(transform: np.ndarray) -> np.ndarray:
    """A 4x4 transform as a Pose's seven numbers: position x y z, orientation x y z w."""
    values = np.empty(7)
    values[:3] = transform[:3, 3]
    values[3:] = rotation_to_quaternion(transform[:3, :3])
    return values


def matrix_to_pose(transform: np.ndarray, pose: Pose | None = None) -> Pose:
    """The pose of a 4x4 transform; filled into `pose` if given."""
    pose = Pose() if pose is None else pose
    x, y, z, qx, qy, qz, qw = matrix_to_pose_values(transform).tolist()
    pose.position.x, pose.position.y, pose.position.z = x, y, z
    pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = \
        qx, qy, qz, qw
    return pose


def joint_path_to_message(path: JointPath, joint_names: tuple[str, ...]) -> JointTrajectory:
    message = JointTrajectory(joint_names=list(joint_names))
    for t, q in zip(path.times, path.positions):
        seconds = int(t)
        message.points.append(JointTrajectoryPoint(
            positions=q.tolist(),
            time_from_start=Duration(sec=seconds, nanosec=int(round((t - seconds) * 1e9)))))
    return message


def joint_path_from_message(message: JointTrajectory,
                            joint_names: tuple[str, ...]) -> JointPath:
    """Parse a trajectory, reordering its joints to `joint_names`; ValueError if unusable."""
    if sorted(message.joint_names) != sorted(joint_names):
        raise ValueError(f'trajectory joints {list(message.joint_names)} are not the '
                         f'robot joints {list(joint_names)}')
    if not message.points:
        raise ValueError('trajectory has no points')
    order = [list(message.joint_names).index(name) for name in joint_names]
    positions = []
    for point in message.points:
        if len(point.positions) != len(joint_names):
            raise ValueError(f'trajectory point has {len(point.positions)} positions, '
                             f'expected {len(joint_names)}')
        positions.append([point.positions[index] for index in order])
    times = [point.time_from_start.sec + 1e-9 * point.time_from_start.nanosec
             for point in message.points]
    return JointPath(np.array(times), np.array(positions))


def time_message(nanoseconds: int) -> Time:
    return Time(sec=int(nanoseconds // 1_000_000_000), nanosec=int(nanoseconds % 1_000_000_000))


def time_to_nanoseconds(stamp: Time) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def seconds_to_nanoseconds(seconds: float) -> int:
    """A time given in float seconds (a parameter, a service's answer) as the integer ns
    stamps and sim steps are counted in. Compare times there: a client's sum of float
    seconds can lie an ulp above the stamp of the very step it names (256.02200000000005 s
    against the step at 256022000000 ns), and a wait for that step then never ends."""
    return int(round(seconds * 1e9))


def pose_times(path: Path) -> np.ndarray:
    """The times (s) of a path's poses from its first. Subtracted in exact integer ns
    first: in float seconds a wall-clock stamp (1.8e9 s) keeps only about 0.24 us, and the
    same path stamped at another time came out with other times."""
    stamps = np.array([time_to_nanoseconds(p.header.stamp) for p in path.poses], dtype=np.int64)
    return (stamps - stamps[0]) * 1e-9 if len(stamps) else np.zeros(0)


def path_message(base_T_poses: np.ndarray, times: np.ndarray, frame_id: str,
                 start_ns: int) -> Path:
    """A time-parametrised gripper path: pose i is stamped start + times[i]."""
    message = Path()
    message.header.frame_id = frame_id
    message.header.stamp = time_message(start_ns)
    for transform, t in zip(base_T_poses, times):
        pose = PoseStamped(pose=matrix_to_pose(transform))
        pose.header.frame_id = frame_id
        pose.header.stamp = time_message(start_ns + seconds_to_nanoseconds(t))
        message.poses.append(pose)
    return message


def message_class(type_name: str) -> type:
    """The Python class of a ROS message type named like 'sensor_msgs/msg/JointState'."""
    package, kind, name = type_name.split('/')
    return getattr(importlib.import_module(f'{package}.{kind}'), name)
