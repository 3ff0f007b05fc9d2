"""What every node of the project shares: the Jazzy main-loop idiom and QoS profiles.

Kept apart from the pure modules of this package, which never import rclpy.
"""

from __future__ import annotations

import _thread
import importlib
import math
import os
import signal
import struct
import sys
import threading
import time
from typing import Any, Callable, Mapping

import numpy as np
import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy import ok as context_ok
from rclpy.exceptions import InvalidParameterValueException, NotInitializedException
from rclpy.executors import (Executor, ExternalShutdownException, MultiThreadedExecutor,
                              SingleThreadedExecutor)
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from belt_description.config import ConfigError, Setting, check_setting

# Results that late joiners must still get (plans, descriptions): the last one, kept.
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
# High-rate state published reliably, so both control loops and recorders can match. The
# history is what a reliable subscriber that missed samples gets them again from: a
# recorder whose process is starved of the CPU for a moment misses every sample beyond what
# Fast DDS's shared-memory port holds (512 for all topics: 64 each at 8 topics), and Fast
# DDS resends on the publisher's heartbeat, every 3 s by default; by then a history of 10
# had long overwritten them (a frozen subscriber lost 83 of 150 per topic in 0.3 s), and
# one of 1000 still lost 25 in a 60 s run at 500 Hz. 5000 is 10 s at 500 Hz, 5 s of a
# lockstep at twice real time (docs/DEMO_RECORDER.md). It costs nothing per publish while
# the subscribers keep up (bench/dds_loss.py --publish-cost).
# The control loops' subscriptions stay depth 1, best effort: newest only.
STATE_PUBLISHER_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5000,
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


def request_realtime_priority(priority: int) -> str | None:
    """Run the calling thread under SCHED_FIFO at `priority` (Linux); why not, if refused.

    A control loop on a loaded machine otherwise waits for a core behind every runnable
    thread of every process when its sleep ends. 0 keeps normal scheduling.
    """
    if priority <= 0:
        return None
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))  # 0: this thread
    except (AttributeError, OSError) as error:
        return f'no SCHED_FIFO priority {priority} ({error}): normal scheduling'
    return None


def request_cpu(cpu: int) -> str | None:
    """Run the calling thread on `cpu` alone, and the process's other threads (and those
    they start later) on the others it may use; why not, if refused (Linux).

    Nothing else of the process then evicts the thread's caches between its cycles; with
    the CPU isolated from the scheduler (the kernel's `isolcpus=`), nothing at all.
    """
    if cpu < 0:
        return None
    try:
        allowed = os.sched_getaffinity(0)
        others = (allowed - {cpu}) or allowed
        me = threading.get_native_id()
        for task in os.listdir('/proc/self/task'):
            if int(task) != me:
                try:
                    os.sched_setaffinity(int(task), others)
                except ProcessLookupError:
                    pass  # the thread ended meanwhile
        os.sched_setaffinity(0, {cpu})
    except (AttributeError, OSError) as error:
        return f'not pinned to CPU {cpu} ({error})'
    return None


class CpuLatencyRequest:
    """A PM QoS request that every CPU wake within `microseconds`, held while open.

    Written to /dev/cpu_dma_latency as cyclictest does: idle CPUs then skip the states
    that are slow to leave (in a virtual machine, halting the virtual CPU, after which a
    control cycle ran two to three times slower). The kernel drops the request when the
    file closes, with the process at the latest. It costs power: idle CPUs poll.
    """

    PATH = '/dev/cpu_dma_latency'

    def __init__(self, microseconds: int) -> None:
        self._fd: int | None = None
        self.refused: str | None = None
        if microseconds < 0:
            return
        try:
            self._fd = os.open(self.PATH, os.O_WRONLY)
            os.write(self._fd, struct.pack('i', microseconds))
        except OSError as error:
            self.close()
            self.refused = f'no CPU wake-up latency request of {microseconds} us ({error})'

    @property
    def active(self) -> bool:
        return self._fd is not None

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


# How long, after a SIGINT, rclpy's signal thread gets to shut the context down.
SIGINT_SHUTDOWN_WAIT = 1.0  # s


class _SigintWatcher:
    """Wakes the executor once a SIGINT has shut the context down.

    rclpy's handler, which chains to ours, leaves it to a thread of its own to trigger the
    executors' SIGINT guard conditions and to shut the context down. An executor that the
    guard woke before the context was down goes back to waiting, and with nothing else due
    (a node on /clock after the simulator stopped) it never wakes again. So a thread waits
    for the context to go down and then wakes the executor, which sees that and leaves
    spin. Not the handler itself: it runs between two bytecodes of the main thread, which
    may hold the context's lock (rclpy.ok) at that moment, and it must take no lock the
    main thread can hold.
    """

    def __init__(self) -> None:
        self.signalled = threading.Event()  # set only by the handler, waited on only here
        self.executor: Executor | None = None  # the one run_node spins
        threading.Thread(target=self._watch, name='sigint_watcher', daemon=True).start()

    def on_sigint(self, signum: int, frame: object) -> None:
        signal.signal(signal.SIGINT, signal.default_int_handler)  # a second one interrupts
        self.signalled.set()

    def _watch(self) -> None:
        self.signalled.wait()
        deadline = time.monotonic() + SIGINT_SHUTDOWN_WAIT
        while context_ok() and time.monotonic() < deadline:
            time.sleep(0.001)
        if context_ok():
            _thread.interrupt_main()  # rclpy did not shut down: stop as Python would
        elif self.executor is not None:
            self.executor.wake()


_sigint_watcher: _SigintWatcher | None = None


def init_rclpy(args: list[str] | None = None) -> None:
    """rclpy.init, with a SIGINT shutting the context down instead of raising on any line.

    rclpy's handler chains to the one it replaced, and Python's default raises
    KeyboardInterrupt on whatever line the main thread is at. Inside the executor's
    ThreadPoolExecutor.submit, between a new worker's start and its registration, that
    leaves a worker the interpreter's exit waits for forever (a policy_server hung so in 3
    of 85 stops). Our handler goes in before rclpy.init, so that rclpy chains to it; once
    per process (a second signal.signal would replace rclpy's handler, which rclpy does
    not install again).
    """
    global _sigint_watcher
    if _sigint_watcher is None:
        _sigint_watcher = _SigintWatcher()
        signal.signal(signal.SIGINT, _sigint_watcher.on_sigint)
    rclpy.init(args=args)
    if _sigint_watcher.signalled.is_set():
        rclpy.try_shutdown()  # the SIGINT came before rclpy's handler was in place


def run_node(make_node: Callable[[], Node], args: list[str] | None = None,
             threads: int = 1) -> int:
    """Create the node, spin it until SIGINT or shutdown, and clean up (Jazzy idiom).

    `threads` > 1 spins a MultiThreadedExecutor, for nodes whose long service calls must
    not stall their other callbacks (those sit in separate callback groups).
    A configuration or parameter error is reported on stderr as one line and gives exit
    code 2 instead of a traceback.
    """
    init_rclpy(args)
    node = None
    try:
        node = make_node()
        executor = (MultiThreadedExecutor(num_threads=threads) if threads > 1
                    else SingleThreadedExecutor())
        executor.add_node(node)
        _sigint_watcher.executor = executor
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ConfigError, ValueError, InvalidParameterValueException) as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
    except (_rclpy.RCLError, RuntimeError, NotInitializedException):
        # SIGINT shuts the context down from rclpy's signal handler; if that lands while the
        # executor builds its wait set or takes a message, rclpy raises RCLError (or a
        # pybind11 RuntimeError from the take) instead of ExternalShutdownException, and a
        # node still being built gets NotInitializedException. That is a clean shutdown
        # too; with the context still up it is a real error.
        if context_ok():
            raise
    finally:
        _sigint_watcher.executor = None
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


def declare_settings(node: Node, settings: Mapping[str, Setting],
                     defaults: Mapping[str, Any]) -> None:
    """Declare each setting as a parameter of its dotted name, default and range."""
    for name, setting in settings.items():
        descriptor = ParameterDescriptor(description=setting.description,
                                         read_only=setting.read_only)
        bounded = math.isfinite(setting.minimum) and math.isfinite(setting.maximum)
        if bounded and setting.kind == 'int':
            descriptor.integer_range = [IntegerRange(from_value=int(setting.minimum),
                                                     to_value=int(setting.maximum), step=1)]
        elif bounded and setting.kind == 'float':
            descriptor.floating_point_range = [FloatingPointRange(from_value=setting.minimum,
                                                                  to_value=setting.maximum)]
        node.declare_parameter(name, defaults[name], descriptor)


def current_settings(node: Node, settings: Mapping[str, Setting]) -> dict[str, Any]:
    """The parameters' current values, validated like the file's (ConfigError if not)."""
    values = {}
    for name, setting in settings.items():
        value = node.get_parameter(name).value
        if setting.length is not None:
            value = list(value)
        values[name] = check_setting(f'parameters of {node.get_name()}', name, setting, value)
    return values


# How long a request without a start waits for a node's first /joint_states. Right after
# start-up, discovery on a loaded 2-core machine took over 2 s (seen in CI).
FIRST_JOINT_STATE_WAIT = 5.0  # s


class JointStateMonitor:
    """The newest finite /joint_states of a node, in the robot's joint order, and its age.

    For nodes that need "the robot's current configuration" now and then (the planner's and
    the policy's requests without a start); the 500 Hz controller reads its own.
    """

    def __init__(self, node: Node, joint_names: tuple[str, ...], callback_group=None) -> None:
        from sensor_msgs.msg import JointState
        self.joint_names = tuple(joint_names)
        self.q: np.ndarray | None = None
        self.received = -math.inf   # monotonic time of the newest sample
        node.create_subscription(JointState, '/joint_states', self._on_message,
                                 STATE_SUBSCRIBER_QOS, callback_group=callback_group)

    def _on_message(self, message) -> None:
        try:
            q = np.array([message.position[list(message.name).index(name)]
                          for name in self.joint_names], dtype=float)
        except (ValueError, IndexError):
            return  # not this robot's joints
        if np.all(np.isfinite(q)):
            self.q, self.received = q, time.monotonic()

    def current(self, max_age: float = 1.0, wait: float = 0.0) -> np.ndarray:
        """The current configuration; LookupError saying why there is none.

        `wait` s are granted for a first sample (right after start-up; the subscription must
        then run in its own callback group of a multi-threaded executor).
        """
        deadline = time.monotonic() + wait
        while self.q is None and time.monotonic() < deadline and context_ok():
            time.sleep(0.01)  # (not past a shutdown: the node is stopping)
        if self.q is None:
            raise LookupError('no /joint_states received' + (f' within {wait:.0f} s'
                                                              if wait else ' yet'))
        age = time.monotonic() - self.received
        if age > max_age:
            raise LookupError(f'the last /joint_states is {age:.1f} s old')
        return self.q.copy()
