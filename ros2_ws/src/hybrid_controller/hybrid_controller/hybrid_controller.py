"""Node `hybrid_controller`: the 500 Hz hybrid position/force controller.

A dedicated thread runs the control law (`control_law.py`) on a monotonic-clock schedule
(never an executor timer): each cycle it takes the newest `/joint_states` and wrist
wrench itself, as CDR bytes (`serialized.py`), from subscriptions of a second node,
`hybrid_controller_loop`, that no executor spins; samples the reference, checks safety
(`safety.py`) and sends joint position targets to the UR ROS 2 driver's
`/forward_position_controller/commands`; a second thread publishes the tool pose and
correction it queues. The node's executor keeps the reference, services, parameters and
diagnostics. The real-time settings (`loop.realtime_priority`, `loop.cpu`,
`loop.cpu_dma_latency_us`; docs/HYBRID_CONTROLLER.md) put the three threads under
SCHED_FIFO in that order, the loop on a CPU of its own, and the CPUs' idle states within
a wake-up latency. With `use_sim_time`
the loop steps once per new `/joint_states` instead, so in the simulator's fast mode it
runs in lockstep with the physics, at whatever speed the machine allows.

Reference: the newest message on `topics.reference`, a `trajectory_msgs/JointTrajectory`
or (`topics.reference_type: path`) a `nav_msgs/Path` with poses stamped at their times.
With `loop.auto_start` each new reference is followed on arrival, else on `~/start`.

Outputs: the commands, `~/tool_pose` (PoseStamped, measured), `~/correction`
(Vector3Stamped: measured tool position minus the reference, base frame, while following)
and `/diagnostics` (rate, period jitter, overruns, compute time, state, hold reason).
Services: `~/start` and `~/stop` (Trigger: follow the latest reference from its start;
stop and hold), `~/hold` (SetBool: true freezes the reference time where it is, false
resumes). Any safety fault holds the arm where it is and says why; faults of the inputs
clear by themselves when the inputs are good again, a force beyond its limit or a
reference jump stays held until `~/start` or `~/hold false`.
"""

from __future__ import annotations

import gc
import math
import re
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, Vector3Stamped, WrenchStamped
from nav_msgs.msg import Path
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import JointTrajectory

from belt_common.kinematics import Kinematics
from belt_common.messages import (
    joint_path_from_message,
    matrix_to_pose,
    pose_to_matrix,
    time_to_nanoseconds,
)
from belt_common.node_main import run_node
from belt_common.parameters import NodeParameters
from belt_common.qos import COMMAND_QOS, LATCHED_QOS, STATE_PUBLISHER_QOS, STATE_SUBSCRIBER_QOS
from belt_common.realtime import CpuLatencyRequest, request_cpu, request_realtime_priority
from hybrid_controller.control_law import HybridControlLaw, Reference
from hybrid_controller.controller_config import (
    NODE,
    PACKAGE,
    SETTINGS,
    ControllerConfig,
    build_config,
)
from hybrid_controller.reference import ToolReference
from hybrid_controller.safety import SafetyMonitor, vector_problem
from hybrid_controller.serialized import CommandWriter, JointStateReader, read_wrench

COMMAND_TOPIC = '/forward_position_controller/commands'
WINDOW = 30000  # cycles the loop figures on /diagnostics cover
IDLE_RESYNC_ANGLE = 0.02  # rad: far more than the servo's tracking error while holding
TARE_SAMPLES = 250  # 0.5 s of wrench readings at 500 Hz
STATE_QUEUE = 1000  # tool poses and corrections waiting for their thread (1 s at 500 Hz)
DIAGNOSTICS_PERIOD = 1.0  # s, diagnostic_updater's default
# How long a thread waiting for the GIL lets its holder run before it asks for it (CPython's
# default is 5 ms). Whatever thread holds it when the loop wakes (the executor publishing
# diagnostics, say) makes the loop wait: at most about this long.
GIL_SWITCH_INTERVAL = 1e-4  # s


@dataclass
class Inputs:
    """The newest samples, taken by the loop thread itself; times on the loop's clock (s)."""
    q: np.ndarray | None = None
    q_time: float | None = None
    q_problem: str | None = None
    wrench: np.ndarray | None = None
    wrench_time: float | None = None
    wrench_problem: str | None = None
    guidance: np.ndarray | None = None     # (3,) base frame N, the guidance handle's force
    guidance_time: float | None = None
    guidance_frame: str = ''


class LoopStatistics:
    """The loop's timing over its last `WINDOW` cycles (60 s at 500 Hz).

    Ring buffers the loop thread writes in place: the summary (every second, on the executor
    thread) is then a few order statistics, where turning lists of 30 000 floats into arrays
    held the GIL, and so stalled the loop, for about 12 ms each time.
    """

    def __init__(self, window: int = WINDOW) -> None:
        self.periods = np.full(window, np.nan)  # s between cycle starts
        self.computes = np.full(window, np.nan)  # s from a cycle's start to its end
        self.overran = np.zeros(window, dtype=bool)  # ended after its slot
        self.stepped = np.zeros(window, dtype=bool)  # ran the law (not idle or holding)
        self.cycles = 0

    def record(self, period: float | None, compute: float, overran: bool,
               stepped: bool = True) -> None:
        index = self.cycles % len(self.computes)
        self.periods[index] = np.nan if period is None else period
        self.computes[index] = compute
        self.overran[index] = overran
        self.stepped[index] = stepped
        self.cycles += 1

    def summary(self, period: float) -> dict[str, float]:
        count = min(self.cycles, len(self.computes))
        if count == 0:
            return {'rate_hz': 0.0, 'jitter_p99_ms': 0.0, 'overrun_fraction': 0.0,
                    'compute_median_ms': 0.0, 'stepped_fraction': 0.0, 'cycles': 0}
        periods = self.periods[:count][~np.isnan(self.periods[:count])]
        if periods.size == 0:
            periods = np.full(1, period)
        # Order statistics by np.partition, which releases the GIL while it works (the
        # percentile functions hold it for most of their 0.8 ms, and stall the loop).
        return {'rate_hz': float(1.0 / periods.mean()),
                'jitter_p99_ms': _quantile(np.abs(periods - period), 0.99) * 1e3,
                'overrun_fraction': float(self.overran[:count].mean()),
                'compute_median_ms': _quantile(self.computes[:count], 0.5) * 1e3,
                'stepped_fraction': float(self.stepped[:count].mean()),
                'cycles': self.cycles}


def _quantile(values: np.ndarray, q: float) -> float:
    """The `q` quantile of `values`, linearly interpolated (as numpy's default)."""
    position = q * (len(values) - 1)
    below = int(position)
    above = min(below + 1, len(values) - 1)
    ordered = np.partition(values, (below, above))
    return float(ordered[below] + (position - below) * (ordered[above] - ordered[below]))


class HybridControllerNode(Node):

    def __init__(self) -> None:
        super().__init__(NODE)
        self.parameters = NodeParameters(
            self, PACKAGE, NODE, SETTINGS,
            lambda values: build_config(values, 'hybrid_controller parameters'),
            self._reconfigure)
        self.config: ControllerConfig = self.parameters.config
        self.kinematics = Kinematics()
        self.joint_names = self.kinematics.config.joint_names
        self.base_frame = self.kinematics.config.base_frame
        self.period = 1.0 / self.config.rate_hz
        self.law = HybridControlLaw(self.kinematics, self.config.gains, self.period,
                                    self.config.payload)
        self.monitor = SafetyMonitor(self.config.safety, len(self.joint_names))
        self.sim_time = bool(self.get_parameter('use_sim_time').value)
        self._cpu_latency = CpuLatencyRequest(self.config.cpu_dma_latency_us)
        # This thread spins the executor. Below the loop and the state publisher, but above
        # every normal thread: preempted while it holds the GIL, it would stall the loop.
        for refused in (self._cpu_latency.refused,
                        request_realtime_priority(self.config.realtime_priority - 2)):
            if refused:
                self.get_logger().warn(refused)

        self.command_publisher = self.create_publisher(Float64MultiArray, COMMAND_TOPIC,
                                                       COMMAND_QOS)
        self.tool_pose_publisher = self.create_publisher(PoseStamped, '~/tool_pose',
                                                         STATE_PUBLISHER_QOS)
        self.correction_publisher = self.create_publisher(Vector3Stamped, '~/correction',
                                                          STATE_PUBLISHER_QOS)
        self.diagnostics_publisher = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        # The loop reads its inputs from their CDR bytes and writes its command as bytes
        # (serialized.py: rclpy's message objects were a third of the cycle); the state
        # thread fills the same two messages every time.
        self._joint_state_reader = JointStateReader(self.joint_names)
        self._command_writer = CommandWriter(len(self.joint_names))
        self._tool_pose_message = PoseStamped()
        self._tool_pose_message.header.frame_id = self.base_frame
        self._correction_message = Vector3Stamped()
        self._correction_message.header.frame_id = self.base_frame
        # Tool pose and correction go out from a thread of their own (the idea of
        # ros2_control's realtime publisher): in the running graph each publication costs
        # about 80 us, so the loop only queues what it measured and publishes the command.
        self._state_queue: deque[tuple[str, int, np.ndarray]] = deque(maxlen=STATE_QUEUE)
        self._state_ready = threading.Event()
        # The executor's callbacks hand the loop a new reference and requests under the
        # lock; the sensor inputs belong to the loop thread alone.
        self._lock = threading.Lock()
        self._reference: ToolReference | None = None
        self._reference_serial = 0
        self._inputs = Inputs()
        # The sensor's noise (about 2 N here, 5 N on a UR10e) would put a single sample's
        # error into the bias: the tare averages the last TARE_SAMPLES readings.
        self._recent_wrenches: deque[np.ndarray] = deque(maxlen=TARE_SAMPLES)
        # The loop thread takes the two 500 Hz inputs itself, from subscriptions of a second
        # node that no executor spins: delivered by this node's executor thread they cost
        # 0.2 ms of GIL each (rclpy's wait-set bookkeeping), which the loop thread waited for.
        # The executor is left with the reference, services, parameters and diagnostics.
        # (The pattern of rclpy's own wait_for_message: a wait set and take_message.)
        self._input_node = Node('hybrid_controller_loop', context=self.context,
                                start_parameter_services=False)
        self._joint_state_input = self._input_node.create_subscription(
            JointState, '/joint_states', lambda _: None, STATE_SUBSCRIBER_QOS)
        self._wrench_input = self._input_node.create_subscription(
            WrenchStamped, self.config.wrench_topic, lambda _: None, STATE_SUBSCRIBER_QOS)
        self._guidance_input = (None if self.config.guidance_topic is None else
                                self._input_node.create_subscription(
                                    WrenchStamped, self.config.guidance_topic, lambda _: None,
                                    STATE_SUBSCRIBER_QOS))
        self._joint_state_wait = _rclpy.WaitSet(1, 0, 0, 0, 0, 0, self.context.handle)
        if self.config.reference_type == 'trajectory':
            self.create_subscription(JointTrajectory, self.config.reference_topic,
                                     self._on_trajectory, LATCHED_QOS)
        else:
            self.create_subscription(Path, self.config.reference_topic, self._on_path,
                                     LATCHED_QOS)
        self.create_service(Trigger, '~/start', self._on_start)
        self.create_service(Trigger, '~/stop', self._on_stop)
        self.create_service(SetBool, '~/hold', self._on_hold)

        # Loop state, owned by the loop thread; requests from services go through flags.
        self._requests: list[str] = []
        self._following: ToolReference | None = None
        self._followed_serial = 0
        self._reference_time = 0.0
        self._held_by_user = False
        # A latched fault (force limit, reference jump) holds until ~/start or ~/hold false;
        # an input fault (stale, NaN, wrongly sized) holds only while it lasts.
        self._latched_fault: str | None = None
        self._input_fault: str | None = None
        self._last_logged: dict[str, float] = {}
        self._state = 'waiting for /joint_states'
        self._previous_reference: np.ndarray | None = None
        self._statistics = LoopStatistics()
        self._cycle_count = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name='control_loop', daemon=True)
        self._state_thread = threading.Thread(target=self._publish_states,
                                              name='state_publisher', daemon=True)
        self._thread.start()
        self._state_thread.start()
        self.create_timer(DIAGNOSTICS_PERIOD, self._publish_diagnostics)

    # --- inputs -------------------------------------------------------------------------

    def _loop_time(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9 if self.sim_time else time.monotonic()

    def _take_newest(self, subscription) -> tuple[bytes, float] | None:
        """The newest message waiting in a loop input, serialized, and when it arrived
        (monotonic s). The inputs keep one message (depth 1): one take gets the newest."""
        with subscription.handle:
            taken = subscription.handle.take_message(subscription.msg_type, True)
        if taken is None:
            return None
        raw, info = taken
        now, wall_now = time.monotonic(), time.time_ns()
        received = info.get('received_timestamp') or wall_now  # the middleware's, wall clock
        return raw, now - max(wall_now - received, 0) * 1e-9

    def _take_inputs(self) -> None:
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

    def _wait_for_joint_state(self, timeout: float) -> bool:
        """Block until a joint state is waiting (lockstep), at most `timeout` s."""
        wait_set = self._joint_state_wait
        with self._joint_state_input.handle:
            wait_set.clear_entities()
            wait_set.add_subscription(self._joint_state_input.handle)
            wait_set.wait(int(timeout * 1e9))
            return bool(wait_set.get_ready_entities('subscription'))

    def _input_time(self, stamp_ns: int, arrival: float) -> float:
        """A sample's time on the loop's clock: its stamp on sim time, else its arrival."""
        return stamp_ns * 1e-9 if self.sim_time else arrival

    def _read_joint_state(self, raw: bytes, arrival: float) -> None:
        inputs = self._inputs
        try:
            stamp_ns, q = self._joint_state_reader.read(raw)
        except ValueError as error:  # malformed, or without a robot joint
            inputs.q_problem = str(error)
            return
        inputs.q_problem = vector_problem('joint state', q, len(self.joint_names))
        if inputs.q_problem is None:
            inputs.q, inputs.q_time = q, self._input_time(stamp_ns, arrival)

    def _read_wrench(self, raw: bytes, arrival: float) -> None:
        inputs = self._inputs
        try:
            stamp_ns, _, wrench = read_wrench(raw)
        except ValueError as error:
            inputs.wrench_problem = f'wrench: {error}'
            return
        inputs.wrench_problem = vector_problem('wrench', wrench, 6)
        if inputs.wrench_problem is None:
            inputs.wrench = wrench
            inputs.wrench_time = self._input_time(stamp_ns, arrival)
            self._recent_wrenches.append(wrench)

    def _read_guidance(self, raw: bytes, arrival: float) -> None:
        try:
            stamp_ns, frame, wrench = read_wrench(raw)
        except ValueError as error:
            self.get_logger().warn(f'ignoring {self.config.guidance_topic}: {error}',
                                   throttle_duration_sec=1.0)
            return
        force = wrench[:3]
        problem = vector_problem('guidance force', force, 3) or (
            None if frame in ('', self.base_frame, self.kinematics.config.tool_frame)
            else f'guidance force in frame {frame!r}')
        if problem:
            # An unusable reading: the person's push counts as none (the admittance holds).
            self.get_logger().warn(f'ignoring {self.config.guidance_topic}: {problem}',
                                   throttle_duration_sec=1.0)
            return
        inputs = self._inputs
        inputs.guidance_frame, inputs.guidance = frame, force
        inputs.guidance_time = self._input_time(stamp_ns, arrival)

    def _guidance_force(self, inputs: Inputs, now: float,
                        base_T_tool: np.ndarray) -> np.ndarray | None:
        """The handle's push in the base frame; zero once it is stale (nobody pushing)."""
        if self._guidance_input is None:
            return None
        stale = self.config.safety.wrench_timeout
        if inputs.guidance is None or now - inputs.guidance_time > stale:
            return np.zeros(3)
        if inputs.guidance_frame == self.kinematics.config.tool_frame:
            return base_T_tool[:3, :3] @ inputs.guidance
        return inputs.guidance

    def _set_reference(self, reference: ToolReference, source: str) -> None:
        with self._lock:
            self._reference = reference
            self._reference_serial += 1
            if self.config.auto_start:
                self._requests.append('start')
        self.get_logger().info(f'new reference from {source}: {len(reference.times)} poses, '
                               f'{reference.duration:.2f} s')

    def _on_trajectory(self, message: JointTrajectory) -> None:
        try:
            path = joint_path_from_message(message, self.joint_names)
            reference = ToolReference.from_joint_path(path, self.kinematics)
        except ValueError as error:
            self.get_logger().error(f'rejecting trajectory reference: {error}')
            return
        self._set_reference(reference, self.config.reference_topic)

    def _on_path(self, message: Path) -> None:
        try:
            if not message.poses:
                raise ValueError('path has no poses')
            if message.header.frame_id and message.header.frame_id != self.base_frame:
                raise ValueError(f'path is in {message.header.frame_id!r}, not {self.base_frame!r}')
            times = np.array([time_to_nanoseconds(p.header.stamp) for p in message.poses]) * 1e-9
            poses = np.array([pose_to_matrix(p.pose) for p in message.poses])
            reference = ToolReference.from_poses(times, poses)
        except ValueError as error:
            self.get_logger().error(f'rejecting path reference: {error}')
            return
        if len(message.poses) > 1 and reference.duration <= 0.0:
            self.get_logger().error('rejecting path reference: poses are not time-stamped')
            return
        self._set_reference(reference, self.config.reference_topic)

    def _reconfigure(self, config: ControllerConfig) -> None:
        """An accepted parameter change: the loop takes the new configuration next cycle."""
        with self._lock:
            self.config = config
            self._requests.append('reconfigure')

    # --- services -----------------------------------------------------------------------

    def _request(self, what: str) -> None:
        with self._lock:
            self._requests.append(what)

    def _on_start(self, request: Trigger.Request, response: Trigger.Response):
        with self._lock:
            has_reference = self._reference is not None
        if not has_reference:
            response.message = 'no reference received yet'
            return response
        self._request('start')
        response.success, response.message = True, 'following the latest reference'
        return response

    def _on_stop(self, request: Trigger.Request, response: Trigger.Response):
        self._request('stop')
        response.success, response.message = True, 'stopped; holding position'
        return response

    def _on_hold(self, request: SetBool.Request, response: SetBool.Response):
        self._request('hold' if request.data else 'resume')
        response.success = True
        response.message = 'holding' if request.data else 'resuming'
        return response

    # --- the loop -----------------------------------------------------------------------

    def _handle_requests(self, requests: list[str], reference: ToolReference | None,
                         serial: int) -> None:
        inputs = self._inputs
        deferred = []
        for what in requests:
            if what == 'reconfigure':
                self.law.set_gains(self.config.gains)
                self.law.payload = self.config.payload
                self.monitor = SafetyMonitor(self.config.safety, len(self.joint_names))
            elif what == 'start':
                if reference is not None and inputs.q is not None:
                    self._start(reference, serial)
                else:
                    deferred.append(what)  # a reference before the first joint state
            elif what == 'stop':
                self._following, self._state = None, 'stopped: holding position'
            elif what == 'hold':
                self._held_by_user = True
            elif what == 'resume':
                self._held_by_user, self._latched_fault = False, None
                self.law.reset_filter()  # readings from before the hold are stale
        if deferred:
            with self._lock:
                self._requests[:0] = deferred

    def _start(self, reference: ToolReference, serial: int) -> None:
        inputs = self._inputs
        self.law.reset(inputs.q)
        tool = self.kinematics.frame_pose(inputs.q)[:3, 3]
        problem = self.monitor.check_reference_step(tool, reference.sample(0.0).position,
                                                    'reference start (from the tool)')
        if problem:
            self._following, self._latched_fault = None, problem
            self.get_logger().error(f'not following: {problem}')
            return
        if self.config.tare_on_start and inputs.wrench is not None:
            self.law.tare(np.mean(self._recent_wrenches, axis=0), inputs.q)
        self._following, self._followed_serial = reference, serial
        self._reference_time, self._latched_fault, self._held_by_user = 0.0, None, False
        self._previous_reference = None

    def _cycle(self, now: float) -> bool:
        """One cycle of the loop; whether the law stepped (False: idle or holding)."""
        self._take_inputs()
        inputs = self._inputs
        if self._requests:  # (an unlocked peek: the callbacks only ever add to the list)
            with self._lock:
                requests, self._requests = self._requests, []
                reference, serial = self._reference, self._reference_serial
            self._handle_requests(requests, reference, serial)
        # The readers checked each sample's values: what is left is whether they are fresh.
        fault = (inputs.q_problem or inputs.wrench_problem
                 or self.monitor.check_ages(now, inputs.q_time, inputs.wrench_time,
                                            self.config.require_wrench))
        self._cycle_count += 1
        publish_state = self._cycle_count % self.config.state_divider == 0
        stamp = self._stamp_ns() if publish_state else 0
        # The measured tool pose, once per cycle: published, checked and used by the law.
        base_T_tool = (self.kinematics.frame_pose(inputs.q)
                       if inputs.q is not None and inputs.q_problem is None else None)
        if publish_state and base_T_tool is not None:
            self._state_queue.append(('tool_pose', stamp, base_T_tool))
        self._input_fault = fault
        if fault:
            self._hold(fault, latched=False)
            return False
        if self._following is None:
            self._state = ('idle: no reference' if self._latched_fault is None
                           else f'holding: {self._latched_fault}')
            self._adopt_moved_arm(inputs.q)
            if self.sim_time:
                # In lockstep the simulator waits for a command after every state: answer
                # each one, holding where the arm was last commanded (or is).
                self._send(self.law.q_command)
            return False
        if self._held_by_user or self._latched_fault:
            self._send(self.law.q_command)
            self._state = 'holding: ' + (self._latched_fault or 'on request')
            return False
        sample = self._following.sample(self._reference_time)
        jump = self.monitor.check_reference_step(self._previous_reference, sample.position)
        if jump:
            self._hold(jump, latched=True)
            return False
        external = None
        if inputs.wrench is not None:
            # The limit applies to each raw sample: the filter would delay a hold by cycles.
            reading, external = self.law.sense(inputs.wrench, base_T_tool[:3, :3])
            excess = self.monitor.check_wrench(reading)
            if excess:
                self._hold(excess, latched=True)
                return False
        out = self.law.step(inputs.q, inputs.wrench, Reference(
            sample.position, sample.rotation, sample.velocity,
            force_setpoint=self.config.force_setpoint), base_T_tool,
            self._guidance_force(inputs, now, base_T_tool), external)
        self._send(out.q_command)
        if publish_state:
            self._state_queue.append(('correction', stamp, out.correction))
        self._previous_reference = sample.position
        self._reference_time += self.period
        self._state = 'at the reference end' if sample.finished else 'following'
        return True

    def _adopt_moved_arm(self, q: np.ndarray) -> None:
        """While idle, an arm far from its last command was moved or reset from outside
        (the simulator's `~/reset`, the pendant's freedrive): hold it where it now is
        instead of driving it back."""
        if self.law.q_command is None:
            self.law.reset(q)  # the first state: hold the arm here (echoing it would creep)
            return
        moved = float(np.max(np.abs(q - self.law.q_command)))
        if moved > IDLE_RESYNC_ANGLE:
            self.law.reset(q)
            self.get_logger().info(f'idle: the arm moved {moved:.3f} rad from the last '
                                   'command; holding it where it is')

    def _hold(self, reason: str, latched: bool) -> None:
        # Log each kind of fault when it starts, then at most once a second: input faults
        # come and go with the machine's load.
        kind = re.sub(r'[-+\d.]+', '#', reason)  # the reason without its numbers
        now = time.monotonic()
        if latched or now - self._last_logged.get(kind, -np.inf) > 1.0:
            self._last_logged[kind] = now
            if latched:
                self.get_logger().error(f'holding until ~/start or ~/hold false: {reason}')
            else:
                self.get_logger().warn(f'holding: {reason}')
        if latched:
            self._latched_fault = reason
        self._state = f'holding: {reason}'
        if self.law.q_command is not None and self._following is not None:
            self._send(self.law.q_command)  # stay where the arm was commanded to be

    def _send(self, q: np.ndarray) -> None:
        self.command_publisher.publish(self._command_writer.write(q))

    def _stamp_ns(self) -> int:
        """Now on the node's ROS clock (ns): the system clock, or /clock with use_sim_time."""
        return self.get_clock().now().nanoseconds if self.sim_time else time.time_ns()

    def _publish_states(self) -> None:
        """The state publisher thread: the queued tool poses and corrections, in order."""
        # Just below the loop: above every normal thread (which could keep it from running
        # while it holds the GIL the loop needs), never ahead of the loop itself.
        request_realtime_priority(self.config.realtime_priority - 1)
        pose, correction = self._tool_pose_message, self._correction_message
        while not self._stop.is_set():
            self._state_ready.wait(0.1)
            self._state_ready.clear()
            while self._state_queue and self.context.ok():
                kind, stamp_ns, value = self._state_queue.popleft()
                try:
                    if kind == 'tool_pose':
                        pose.header.stamp.sec, pose.header.stamp.nanosec = divmod(stamp_ns, 10**9)
                        matrix_to_pose(value, pose.pose)
                        self.tool_pose_publisher.publish(pose)
                    else:
                        correction.header.stamp.sec, correction.header.stamp.nanosec = \
                            divmod(stamp_ns, 10**9)
                        correction.vector.x, correction.vector.y, correction.vector.z = \
                            value.tolist()
                        self.correction_publisher.publish(correction)
                except Exception as error:  # noqa: BLE001 - shutting down, or a real fault
                    if self.context.ok():
                        self.get_logger().error(f'publishing {kind} failed: {error!r}')

    def _run(self) -> None:
        for refused in (request_realtime_priority(self.config.realtime_priority),
                        request_cpu(self.config.cpu)):
            if refused:
                self.get_logger().warn(f'control loop: {refused}')
        # The modules and the node are built: move their objects out of the garbage
        # collector's view, or a full collection in the loop would walk all of them (40 ms).
        gc.freeze()
        sys.setswitchinterval(GIL_SWITCH_INTERVAL)
        statistics = self._statistics
        last = None
        next_tick = time.monotonic()
        while not self._stop.is_set() and self.context.ok():
            if self.sim_time:
                # One cycle per new joint state: lockstep with the simulator's steps (after
                # 0.5 s without one the cycle runs anyway, and holds on the stale state).
                waited_until = time.monotonic() + 0.5
                while not self._stop.is_set() and time.monotonic() < waited_until:
                    if self._wait_for_joint_state(0.05):
                        break
                now = self._loop_time()
            else:
                delay = next_tick - time.monotonic()
                if delay > 0.0:
                    time.sleep(delay)
                now = time.monotonic()
            started = time.monotonic()
            period = None if last is None else started - last
            last = started
            if not self.context.ok():
                break  # shutting down: nothing may be published any more
            stepped = False
            try:
                stepped = self._cycle(now)
            except Exception as error:  # a bug must hold the arm, not kill the loop
                if not self.context.ok():
                    break  # the context went down during the cycle: shutting down
                self.get_logger().error(f'control cycle failed: {error!r}')
                self._following = None
                self._latched_fault = f'control cycle failed: {error!r}'
                self._state = f'holding: {self._latched_fault}'
            if self._state_queue:
                self._state_ready.set()  # wake the state publisher, once per cycle
            ended = time.monotonic()
            overran = False
            if not self.sim_time:
                next_tick += self.period
                overran = ended > next_tick
                if overran:
                    # Skip the slot that has begun rather than start it late: caught up in
                    # a burst, a SCHED_FIFO loop that falls behind would hold a core
                    # against every other process.
                    next_tick += math.ceil((ended - next_tick) / self.period) * self.period
            statistics.record(period, ended - started, overran, stepped)

    def _publish_diagnostics(self) -> None:
        summary = self._statistics.summary(self.period)
        status = DiagnosticStatus(name='hybrid_controller: loop', hardware_id='hybrid_controller',
                                  message=self._state)
        status.level = DiagnosticStatus.WARN if self._state.startswith('holding') else \
            DiagnosticStatus.OK
        status.values = [KeyValue(key=key, value=f'{value:.6g}') for key, value in summary.items()]
        reason = self._latched_fault or self._input_fault or (
            'on request' if self._held_by_user else '')
        status.values.append(KeyValue(key='hold_reason', value=reason))
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self.diagnostics_publisher.publish(array)

    def destroy_node(self) -> None:
        self._stop.set()
        self._state_ready.set()
        self._thread.join(timeout=1.0)
        self._state_thread.join(timeout=1.0)
        self._input_node.destroy_node()
        self._cpu_latency.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return run_node(HybridControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
