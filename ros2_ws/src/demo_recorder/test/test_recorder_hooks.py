"""The recorder's test hook: a writer stall given by the environment, not a parameter."""

import pytest

from belt_description.config import ConfigError
from demo_recorder.recorder import WRITER_STALL_VARIABLE, writer_stall


def test_the_writer_stall_test_hook_is_read_from_the_environment():
    assert writer_stall({}) == 0.0
    assert writer_stall({WRITER_STALL_VARIABLE: '1.5'}) == 1.5
    for bad in ('-1', '61', 'slow', 'nan'):
        with pytest.raises(ConfigError, match=f'{WRITER_STALL_VARIABLE}: must be a number'):
            writer_stall({WRITER_STALL_VARIABLE: bad})
