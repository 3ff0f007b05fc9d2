"""The control loop's sensor inputs, taken by the loop thread itself.

`/joint_states`, the wrist wrench and (optionally) the guidance handle's wrench arrive at
500 Hz. Delivered by the node's executor thread they would cost the loop thread its wait for
the GIL while rclpy's wait-set bookkeeping ran. So they are subscriptions of a second node,
`hybrid_controller_loop`, that no executor spins: each cycle the loop takes the newest
message of each itself, as CDR bytes (`belt_common.serialized`: rclpy's message objects
would cost a large part of the cycle), and reads it here (the pattern of rclpy's own
wait_for_message: `belt_common.rclpy_internals`). The values and times held here belong to
the loop thread alone; times are on the loop's clock (s).
"""

from __future__ import annotations

import time
from collections import deque

import numpy as np
from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState

from belt_common.qos import NEWEST_DELIVERED_QOS, STATE_SUBSCRIBER_QOS
from belt_common.rclpy_internals import SubscriptionWaitSet, take_one
from belt_common.serialized import JointStateReader, read_stamped
from hybrid_controller.safety import SafetyMonitor, vector_problem

TARE_SAMPLES = 250  # 0.5 s of wrench readings at 500 Hz


class LoopInputs:
    """The newest joint positions, wrench and guidance force, with their times and faults."""

    def __init__(self, context, joint_names: tuple[str, ...], wrench_topic: str,
                 guidance_topic: str | None, base_frame: str, tool_frame: str,
                 sim_time: bool, logger) -> None:
        self.q: np.ndarray | None = None
        self.q_time: float | None = None
        self.q_stamp_ns = 0  # the joint state's header stamp
        self.q_at_rest = False  # its velocities all exactly zero (an arm placed there)
        self.q_problem: str | None = None
        self.wrench: np.ndarray | None = None
        self.wrench_time: float | None = None
        self.wrench_problem: str | None = None
        self.guidance: np.ndarray | None = None  # (3,) N, the guidance handle's force
        self.guidance_time: float | None = None
        self.guidance_frame = ''
        # The sensor's noise (about 2 N here, 5 N on a UR10e) would put a single sample's
        # error into the bias: the tare averages the last TARE_SAMPLES readings.
        self.recent_wrenches: deque[np.ndarray] = deque(maxlen=TARE_SAMPLES)
        self._dof = len(joint_names)
        self._base_frame, self._tool_frame = base_frame, tool_frame
        self._guidance_topic = guidance_topic
        self._sim_time = sim_time
        self._logger = logger
        self._joint_state_reader = JointStateReader(joint_names)
        self.node = Node('hybrid_controller_loop', context=context,
                         start_parameter_services=False)
        qos = NEWEST_DELIVERED_QOS if sim_time else STATE_SUBSCRIBER_QOS
        # The callbacks never run: nothing spins this node.
        self._joint_state_input = self.node.create_subscription(
            JointState, '/joint_states', lambda _: None, qos)
        self._wrench_input = self.node.create_subscription(
            WrenchStamped, wrench_topic, lambda _: None, qos)
        self._guidance_input = (None if guidance_topic is None else
                                self.node.create_subscription(
                                    WrenchStamped, guidance_topic, lambda _: None, qos))
        self._joint_state_wait = SubscriptionWaitSet(context, 1)
        self._step_inputs_wait = SubscriptionWaitSet(context, 2)

    def destroy(self) -> None:
        self.node.destroy_node()

    def take(self) -> None:
        """Read the newest message of each input that has one waiting."""
        joint_state = self._take_newest(self._joint_state_input)
        if joint_state is not None:
            self._read_joint_state(*joint_state)
        wrench = self._take_newest(self._wrench_input)
        if wrench is not None:
            self._read_wrench(*wrench)
        if self._guidance_input is not None:
            guidance = self._take_newest(self._guidance_input)
            if guidance is not None:
                self._read_guidance(*guidance)

    def take_step(self, timeout: float) -> None:
        """Lockstep (sim time): take the newest inputs, then wait up to `timeout` s for the
        wrench and guidance force of the joint state's step, when they have come before (the
        simulator sends them with it: a cycle must not see one step's joints with the last
        step's forces, depending on which message the middleware delivered first)."""
        self.take()
        deadline = time.monotonic() + timeout
        while self.q_time is not None:
            behind = [subscription for subscription, sample_time in (
                (self._wrench_input, self.wrench_time),
                (self._guidance_input, self.guidance_time))
                if subscription is not None and sample_time is not None
                and sample_time < self.q_time]
            remaining = deadline - time.monotonic()
            if not behind or remaining <= 0.0:
                return
            self._step_inputs_wait.wait(behind, remaining)
            self.take()

    def wait_for_joint_state(self, timeout: float) -> bool:
        """Block until a joint state is waiting (lockstep), at most `timeout` s."""
        ready, _ = self._joint_state_wait.wait((self._joint_state_input,), timeout)
        return ready

    def problem(self, now: float, monitor: SafetyMonitor, require_wrench: bool) -> str | None:
        """Why the joint state or wrench cannot be used at `now`, or None.

        The readers checked each sample's values: what is left is whether they are fresh.
        """
        return (self.q_problem or self.wrench_problem
                or monitor.check_ages(now, self.q_time, self.wrench_time, require_wrench))

    def guidance_force(self, now: float, base_T_tool: np.ndarray,
                       stale_after: float) -> np.ndarray | None:
        """The handle's push in the base frame; zero once it is older than `stale_after` s
        (nobody pushing); None without a guidance handle."""
        if self._guidance_input is None:
            return None
        if self.guidance is None or now - self.guidance_time > stale_after:
            return np.zeros(3)
        if self.guidance_frame == self._tool_frame:
            return base_T_tool[:3, :3] @ self.guidance
        return self.guidance

    def _take_newest(self, subscription) -> tuple[bytes, float] | None:
        """The newest message waiting in a loop input, serialized, and when it arrived
        (monotonic s). The inputs keep one message (depth 1): one take gets the newest."""
        taken = take_one(subscription, True)
        if taken is None:
            return None
        raw, info = taken
        now, wall_now = time.monotonic(), time.time_ns()
        received = info.get('received_timestamp') or wall_now  # the middleware's, wall clock
        return raw, now - max(wall_now - received, 0) * 1e-9

    def _input_time(self, stamp_ns: int, arrival: float) -> float:
        """A sample's time on the loop's clock: its stamp on sim time, else its arrival."""
        return stamp_ns * 1e-9 if self._sim_time else arrival

    def _read_joint_state(self, raw: bytes, arrival: float) -> None:
        try:
            stamp_ns, q = self._joint_state_reader.read(raw)
        except ValueError as error:  # malformed, or without a robot joint
            self.q_problem = str(error)
            return
        self.q_problem = vector_problem('joint state', q, self._dof)
        if self.q_problem is None:
            self.q, self.q_time = q, self._input_time(stamp_ns, arrival)
            self.q_stamp_ns = stamp_ns
            self.q_at_rest = self._joint_state_reader.at_rest(raw)

    def _read_wrench(self, raw: bytes, arrival: float) -> None:
        try:
            stamp_ns, _, wrench = read_stamped(raw, WrenchStamped)
        except ValueError as error:
            self.wrench_problem = f'wrench: {error}'
            return
        self.wrench_problem = vector_problem('wrench', wrench, 6)
        if self.wrench_problem is None:
            self.wrench = wrench
            self.wrench_time = self._input_time(stamp_ns, arrival)
            self.recent_wrenches.append(wrench)

    def _read_guidance(self, raw: bytes, arrival: float) -> None:
        try:
            stamp_ns, frame, wrench = read_stamped(raw, WrenchStamped)
        except ValueError as error:
            self._logger.warn(f'ignoring {self._guidance_topic}: {error}',
                              throttle_duration_sec=1.0)
            return
        force = wrench[:3]
        problem = vector_problem('guidance force', force, 3) or (
            None if frame in ('', self._base_frame, self._tool_frame)
            else f'guidance force in frame {frame!r}')
        if problem:
            # An unusable reading: the person's push counts as none (the admittance holds).
            self._logger.warn(f'ignoring {self._guidance_topic}: {problem}',
                              throttle_duration_sec=1.0)
            return
        self.guidance_frame, self.guidance = frame, force
        self.guidance_time = self._input_time(stamp_ns, arrival)
