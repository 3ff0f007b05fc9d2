"""What every node of the project shares: the Jazzy main-loop idiom and QoS profiles.

Kept apart from the pure modules of this package, which never import rclpy.
"""

from __future__ import annotations

import importlib
import sys
from typing import Callable

import rclpy
from rclpy import ok as context_ok
from rclpy.exceptions import InvalidParameterValueException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from belt_description.config import ConfigError

# Results that late joiners must still get (plans, descriptions): the last one, kept.
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
# High-rate state published reliably, so both control loops and recorders can match.
STATE_PUBLISHER_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                                 reliability=ReliabilityPolicy.RELIABLE,
                                 durability=DurabilityPolicy.VOLATILE)
# A control loop wants only the newest state; an old sample is worse than none.
STATE_SUBSCRIBER_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                                  reliability=ReliabilityPolicy.BEST_EFFORT,
                                  durability=DurabilityPolicy.VOLATILE)
# Joint commands to the driver: newest only, but delivered.
COMMAND_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)


def message_class(type_name: str) -> type:
    """The Python class of a ROS message type named like 'sensor_msgs/msg/JointState'."""
    package, kind, name = type_name.split('/')
    return getattr(importlib.import_module(f'{package}.{kind}'), name)


def run_node(make_node: Callable[[], Node], args: list[str] | None = None) -> int:
    """Create the node, spin it until SIGINT or shutdown, and clean up (Jazzy idiom).

    A configuration or parameter error is reported on stderr as one line and gives exit
    code 2 instead of a traceback.
    """
    rclpy.init(args=args)
    node = None
    try:
        node = make_node()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except _rclpy.RCLError:
        # SIGINT shuts the context down from rclpy's signal handler; if that lands while the
        # executor builds its wait set, rclpy raises RCLError instead of
        # ExternalShutdownException. That is a clean shutdown too; anything else is not.
        if context_ok():
            raise
    except (ConfigError, ValueError, InvalidParameterValueException) as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
