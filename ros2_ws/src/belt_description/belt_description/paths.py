"""Locate installed package files through the ament index, as ROS tools do."""

from __future__ import annotations

from pathlib import Path

from ament_index_python.packages import get_package_share_directory

PACKAGE = 'belt_description'


def share_file(*parts: str, package: str = PACKAGE) -> Path:
    """Path of an installed file under share/<package>/ (default: belt_description)."""
    return Path(get_package_share_directory(package), *parts)


def urdf_path() -> Path:
    return share_file('urdf', 'ur10e_belt.urdf')
