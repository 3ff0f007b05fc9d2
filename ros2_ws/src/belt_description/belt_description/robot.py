"""The robot's configuration (config/robot.yaml) checked against its URDF."""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from belt_description.config import ConfigError, load_yaml
from belt_description.paths import share_file


@dataclass(frozen=True)
class JointLimits:
    lower: np.ndarray     # rad
    upper: np.ndarray     # rad
    velocity: np.ndarray  # rad/s
    effort: np.ndarray    # N m


@dataclass(frozen=True)
class RobotConfig:
    urdf: Path
    base_frame: str
    tool_frame: str
    gripper_frame: str
    joint_names: tuple[str, ...]
    urdf_limits: JointLimits
    planning_limits: JointLimits  # urdf_limits narrowed by planning_position_limits
    home: np.ndarray


def read_urdf_joint_limits(urdf: Path) -> tuple[dict[str, tuple[float, ...]], set[str]]:
    """Revolute joints' (lower, upper, velocity, effort) and every link name of a URDF."""
    try:
        root = ElementTree.parse(urdf).getroot()
    except (OSError, ElementTree.ParseError) as error:
        raise ConfigError(urdf, '<file>', f'is not a readable URDF: {error}') from error
    limits = {}
    for joint in root.iter('joint'):
        if joint.get('type') in ('revolute', 'continuous'):
            limit = joint.find('limit')
            limits[joint.get('name')] = tuple(float(limit.get(attribute)) for attribute in
                                              ('lower', 'upper', 'velocity', 'effort'))
    links = {link.get('name') for link in root.iter('link')}
    return limits, links


def load_robot_config(path: Path | str | None = None) -> RobotConfig:
    """Load config/robot.yaml (default: the installed one) and check it against the URDF."""
    reader = load_yaml(path or share_file('config', 'robot.yaml'))
    urdf = share_file('urdf', reader.string('urdf'))
    if not urdf.is_file():
        raise reader.error('urdf', f'{urdf} does not exist')
    urdf_joints, links = read_urdf_joint_limits(urdf)

    frames = {}
    for key in ('base_frame', 'tool_frame', 'gripper_frame'):
        frames[key] = reader.string(key, choices=sorted(links))

    joint_names = tuple(reader.string_list('joint_names'))
    unknown = [name for name in joint_names if name not in urdf_joints]
    if unknown:
        raise reader.error('joint_names', f'unknown joint name {unknown[0]!r}; the URDF has '
                           f'{sorted(urdf_joints)}')
    if sorted(joint_names) != sorted(urdf_joints):
        raise reader.error('joint_names', f'must list each of the URDF joints '
                           f'{sorted(urdf_joints)} once, got {list(joint_names)}')
    table = np.array([urdf_joints[name] for name in joint_names])
    urdf_limits = JointLimits(*(table[:, column].copy() for column in range(4)))

    lower, upper = urdf_limits.lower.copy(), urdf_limits.upper.copy()
    planning = reader.section('planning_position_limits')
    for name in planning.keys():
        if name not in joint_names:
            raise planning.error(name, f'unknown joint name {name!r}; expected one of '
                                 f'{list(joint_names)}')
        index = joint_names.index(name)
        low, high = planning.vector(name, 2, minimum=urdf_limits.lower[index],
                                    maximum=urdf_limits.upper[index])
        if low >= high:
            raise planning.error(name, f'lower limit {low} must be below upper {high}')
        lower[index], upper[index] = low, high
    planning.finish()
    planning_limits = JointLimits(lower, upper, urdf_limits.velocity, urdf_limits.effort)

    home_reader = reader.section('home')
    home = np.zeros(len(joint_names))
    for name in home_reader.keys():
        if name not in joint_names:
            raise home_reader.error(name, f'unknown joint name {name!r}; expected one of '
                                    f'{list(joint_names)}')
        index = joint_names.index(name)
        home[index] = home_reader.number(name, minimum=lower[index], maximum=upper[index])
    missing = [name for name in joint_names if not home_reader.has(name)]
    if missing:
        raise home_reader.error(missing[0], 'is missing')
    home_reader.finish()
    reader.finish()
    return RobotConfig(urdf, frames['base_frame'], frames['tool_frame'],
                       frames['gripper_frame'], joint_names, urdf_limits, planning_limits, home)
