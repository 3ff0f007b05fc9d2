"""Fixtures of demo_recorder's tests."""

from pathlib import Path

import pytest
from episode_bags import write_episode


@pytest.fixture
def episode_bag(tmp_path) -> Path:
    path = tmp_path / 'episode_a'
    write_episode(path)
    return path
