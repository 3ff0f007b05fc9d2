"""Fixtures of belt_common's tests: an rclpy context of the test's own."""

import pytest
import rclpy
from rclpy.context import Context


@pytest.fixture
def context():
    """A fresh rclpy context, initialised for the test and shut down after it."""
    context = Context()
    rclpy.init(context=context)
    yield context
    rclpy.try_shutdown(context=context)
