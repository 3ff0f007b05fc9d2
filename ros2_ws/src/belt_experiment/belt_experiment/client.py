"""The experiment's ROS side: one client node that drives the graph as a user would.

It calls the nodes' services (sim reset/evaluate, recorder start/stop, controller
stop, planner batch, policy paths), sets their parameters through the standard
`set_parameters` services, publishes the reference the controller follows (latched, on
`/experiment/reference`) and waits for the sim's hold at an episode's end (`/sim/held`,
latched). It hears the 500 Hz topics (`/clock`, the controller's) only while a wait needs
them: a callback for each kept a tenth of a core of a cell busy. Every wait also watches
the graph's processes, so a node that dies ends the wait with its name within POLL_PERIOD.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable

import numpy as np
import rclpy
from geometry_msgs.msg import PoseStamped, Vector3Stamped
from nav_msgs.msg import Path as PathMessage
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from belt_common.lean_node import LeanNode
from belt_common.messages import (
    pose_times,
    pose_to_matrix,
    seconds_to_nanoseconds,
    time_to_nanoseconds,
)
from belt_common.qos import LATCHED_QOS, NEWEST_DELIVERED_QOS, STATE_SUBSCRIBER_QOS
from belt_common.service_calls import ServiceCallError, call_service, get_parameters, set_parameters

REFERENCE_TOPIC = '/experiment/reference'
TARGET_PULLEY_TOPIC = '/sim/target_pulley'
CORRECTION_TOPIC = '/hybrid_controller/correction'
HELD_TOPIC = '/sim/held'
# s a wait sleeps when nothing arrives. A message or an answer ends the sleep at once, so
# this only bounds how soon a dead node, a wall deadline or a newly discovered service is
# seen. At 0.02 s the wake-ups of an idle wait took 4 % of a core (0.9 % at 0.1 s): a
# client's share of its cell's CPU, which two cells on two cores pay out of each other's.
POLL_PERIOD = 0.1


class GraphError(ServiceCallError):
    """A service failed, refused or timed out, or a wait ran out; the message says which."""


class ExperimentClient(LeanNode):

    def __init__(self, check_graph: Callable[[], None], service_timeout: float) -> None:
        super().__init__('experiment')
        self.check_graph = check_graph
        self.service_timeout = service_timeout
        self.reference_publisher = self.create_publisher(PathMessage, REFERENCE_TOPIC,
                                                         LATCHED_QOS)
        self._correction_subscription = None
        self.corrections: list[Vector3Stamped] = []  # since the last reference published
        # One message a reset or an episode, so heard all along (no subscription to discover
        # per episode).
        self.target_pulley: PoseStamped | None = None  # the newest
        self.create_subscription(PoseStamped, TARGET_PULLEY_TOPIC, self._on_target_pulley,
                                 LATCHED_QOS)
        self.held_ns: int | None = None  # sim time of the sim's newest hold (/sim/held)
        self.create_subscription(Clock, HELD_TOPIC, self._on_held, LATCHED_QOS)
        self._service_clients: dict[str, object] = {}

    def _on_held(self, message: Clock) -> None:
        self.held_ns = time_to_nanoseconds(message.clock)

    def _on_target_pulley(self, message: PoseStamped) -> None:
        self.target_pulley = message

    # --- waiting ---------------------------------------------------------------------------
    def spin_until(self, done: Callable[[], bool], timeout: float, what: str) -> None:
        """Spin until `done()`; GraphError after `timeout` wall seconds; NodeExited (from the
        graph check) within POLL_PERIOD of a node's death."""
        deadline = time.monotonic() + timeout
        while not done():
            self.check_graph()
            if time.monotonic() > deadline:
                raise GraphError(f'{what}: nothing after {timeout:.0f} s')
            rclpy.spin_once(self, timeout_sec=POLL_PERIOD)

    def wait_sim_time(self, sim_time: float, timeout: float, what: str) -> None:
        """Until /clock reaches `sim_time` (s), compared in ns as the sim counts its steps
        (belt_common.messages.seconds_to_nanoseconds says why). Not for the end of an
        episode, where the sim stops publishing /clock: wait_held."""
        target_ns = seconds_to_nanoseconds(sim_time)
        newest: list[int] = []
        subscription = self.create_subscription(
            Clock, '/clock', lambda message: newest.append(time_to_nanoseconds(message.clock)),
            NEWEST_DELIVERED_QOS)
        try:
            self.spin_until(lambda: bool(newest) and newest[-1] >= target_ns, timeout, what)
        finally:
            self.destroy_subscription(subscription)

    def wait_held(self, hold_at: float, timeout: float, what: str) -> None:
        """Until the sim holds (by its schedule, or at its start until the first reset)
        at `hold_at` (s) or later (`/sim/held`)."""
        target_ns = seconds_to_nanoseconds(hold_at)
        self.spin_until(lambda: self.held_ns is not None and self.held_ns >= target_ns,
                        timeout, what)

    def measured_pulley(self, reset_s: float, timeout: float) -> np.ndarray:
        """The target pulley's pose (4x4, base frame) as the cell measured it after the
        reset at sim time `reset_s` (the measurement is stamped with its reset's time)."""
        # Within a microsecond: the reset's time comes as float seconds; an earlier reset's
        # is at least a sim step (2 ms) before.
        after_ns = seconds_to_nanoseconds(reset_s) - 1000
        self.spin_until(lambda: self.target_pulley is not None and time_to_nanoseconds(
            self.target_pulley.header.stamp) >= after_ns, timeout,
            f'{TARGET_PULLEY_TOPIC} after the reset at {reset_s:.3f} s')
        return pose_to_matrix(self.target_pulley.pose)

    # --- services --------------------------------------------------------------------------
    def call(self, service_type, name: str, request, timeout: float | None = None,
             attempts: int = 1):
        return call_service(self, service_type, name, request,
                            self.service_timeout if timeout is None else timeout,
                            self.spin_until, self._service_clients, attempts)

    def wait_service(self, service_type, name: str, timeout: float) -> None:
        """Until service `name` is up (a node just started: its first call then only waits
        for the answer)."""
        if name not in self._service_clients:
            self._service_clients[name] = self.create_client(service_type, name)
        self.spin_until(self._service_clients[name].service_is_ready, timeout,
                        f'service {name} to come up')

    def trigger(self, name: str, timeout: float | None = None, require: bool = True) -> str:
        """Call a std_srvs/Trigger; its message (GraphError if it answers failure and
        `require`)."""
        response = self.call(Trigger, name, Trigger.Request(), timeout)
        if require and not response.success:
            raise GraphError(f'{name}: {response.message}')
        return response.message

    def set_parameters(self, node: str, values: dict[str, object]) -> None:
        results = set_parameters(self, node, values, timeout=self.service_timeout,
                                 spin_until=self.spin_until, clients=self._service_clients)
        for (name, value), result in zip(values.items(), results):
            if not result.successful:
                raise GraphError(f'{node}: parameter {name} = {value!r} refused: '
                                 f'{result.reason}')

    def get_parameters(self, node: str, names: list[str]) -> dict[str, object]:
        return get_parameters(self, node, names, timeout=self.service_timeout,
                              spin_until=self.spin_until, clients=self._service_clients)

    def trigger_json(self, name: str, timeout: float | None = None,
                     require: bool = True) -> dict:
        message = self.trigger(name, timeout, require)
        try:
            return json.loads(message)
        except json.JSONDecodeError as error:
            raise GraphError(f'{name} answered no JSON: {message!r}') from error

    # --- the reference -------------------------------------------------------------------
    def publish_reference(self, path: PathMessage) -> float:
        """Publish the path the controller follows; its duration (s)."""
        if not path.poses:
            raise GraphError('empty reference path')
        # The controller publishes its correction only while it follows a reference: heard
        # from before it can start, until wait_following has one.
        if self._correction_subscription is not None:
            self.destroy_subscription(self._correction_subscription)
        self.corrections = []
        self._correction_subscription = self.create_subscription(
            Vector3Stamped, CORRECTION_TOPIC, self.corrections.append, STATE_SUBSCRIBER_QOS)
        self.reference_publisher.publish(path)
        return float(pose_times(path)[-1])

    def wait_following(self, timeout: float) -> None:
        """Until the controller follows the reference just published (its correction
        arrives); GraphError naming the controller's log if it does not."""
        if self._correction_subscription is None:
            raise GraphError('wait_following before publish_reference')
        try:
            self.spin_until(lambda: bool(self.corrections), timeout,
                            'waiting for the controller')
        except GraphError:
            raise GraphError(f'hybrid_controller did not follow the reference within '
                             f'{timeout:.0f} s (no {CORRECTION_TOPIC}); see its log') from None
        finally:
            self.destroy_subscription(self._correction_subscription)
            self._correction_subscription = None
