"""Node `hybrid_controller`: the 500 Hz hybrid position/force controller.

A dedicated thread runs the control law (`control_law.py`) on a monotonic-clock schedule
(never an executor timer): each cycle it reads the newest `/joint_states` and wrist
wrench, samples the reference, checks safety (`safety.py`) and sends joint position
targets to the UR ROS 2 driver's `/forward_position_controller/commands`. With
`use_sim_time` it steps once per new `/joint_states` instead, so in the simulator's fast
mode it runs in lockstep with the physics, at whatever speed the machine allows.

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

import re
import threading
import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, Vector3Stamped, WrenchStamped
from nav_msgs.msg import Path
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import JointTrajectory

from belt_description.kinematics import Kinematics
from belt_description.messages import (joint_path_from_message, matrix_to_pose, pose_to_matrix,
                                       time_to_nanoseconds)
from belt_description.ros_helpers import (COMMAND_QOS, LATCHED_QOS, STATE_PUBLISHER_QOS,
                                          STATE_SUBSCRIBER_QOS, current_settings,
                                          declare_settings, run_node)
from hybrid_controller.control_law import HybridControlLaw, Reference
from hybrid_controller.controller_config import (SETTINGS, ControllerConfig, build_config,
                                                 default_config_path, read_settings)
from hybrid_controller.reference import ToolReference
from hybrid_controller.safety import SafetyMonitor, vector_problem

COMMAND_TOPIC = '/forward_position_controller/commands'
WINDOW = 30000  # cycles the loop figures on /diagnostics cover
IDLE_RESYNC_ANGLE = 0.02  # rad: far more than the servo's tracking error while holding
TARE_SAMPLES = 250  # 0.5 s of wrench readings at 500 Hz


@dataclass
class Inputs:
    """The newest samples from the callbacks; times on the loop's clock (s)."""
    q: np.ndarray | None = None
    q_time: float | None = None
    q_problem: str | None = None
    wrench: np.ndarray | None = None
    wrench_time: float | None = None
    wrench_problem: str | None = None
    reference: ToolReference | None = None
    reference_serial: int = 0


@dataclass
class LoopStatistics:
    periods: list[float] = field(default_factory=list)
    computes: list[float] = field(default_factory=list)
    overruns: int = 0
    cycles: int = 0

    def summary(self, period: float) -> dict[str, float]:
        """Figures over the last `WINDOW` cycles (60 s at 500 Hz)."""
        periods = np.array(self.periods[-WINDOW:]) if self.periods else np.zeros(1)
        computes = np.array(self.computes[-WINDOW:]) if self.computes else np.zeros(1)
        return {'rate_hz': float(1.0 / periods.mean()) if periods.mean() > 0 else 0.0,
                'jitter_p99_ms': float(np.percentile(np.abs(periods - period), 99) * 1e3),
                'overrun_fraction': self.overruns / max(self.cycles, 1),
                'compute_median_ms': float(np.median(computes) * 1e3),
                'cycles': self.cycles}


class HybridControllerNode(Node):

    def __init__(self) -> None:
        super().__init__('hybrid_controller')
        self.declare_parameter('config_file', str(default_config_path()), ParameterDescriptor(
            description='controller YAML whose values are the defaults of every setting',
            read_only=True))
        declare_settings(self, SETTINGS, read_settings(self.get_parameter('config_file').value))
        self.config: ControllerConfig = build_config(current_settings(self, SETTINGS),
                                                     'hybrid_controller parameters')
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.kinematics = Kinematics()
        self.joint_names = self.kinematics.config.joint_names
        self.base_frame = self.kinematics.config.base_frame
        self.period = 1.0 / self.config.rate_hz
        self.law = HybridControlLaw(self.kinematics, self.config.gains, self.period,
                                    self.config.payload)
        self.monitor = SafetyMonitor(self.config.safety, len(self.joint_names))
        self.sim_time = bool(self.get_parameter('use_sim_time').value)

        self.command_publisher = self.create_publisher(Float64MultiArray, COMMAND_TOPIC,
                                                       COMMAND_QOS)
        self.tool_pose_publisher = self.create_publisher(PoseStamped, '~/tool_pose',
                                                         STATE_PUBLISHER_QOS)
        self.correction_publisher = self.create_publisher(Vector3Stamped, '~/correction',
                                                          STATE_PUBLISHER_QOS)
        self.diagnostics_publisher = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self._lock = threading.Lock()
        self._new_state = threading.Condition(self._lock)
        self._inputs = Inputs()
        # The sensor's noise (about 2 N here, 5 N on a UR10e) would put a single sample's
        # error into the bias: the tare averages the last TARE_SAMPLES readings.
        self._recent_wrenches: deque[np.ndarray] = deque(maxlen=TARE_SAMPLES)
        self.create_subscription(JointState, '/joint_states', self._on_joint_state,
                                 STATE_SUBSCRIBER_QOS)
        self.create_subscription(WrenchStamped, self.config.wrench_topic, self._on_wrench,
                                 STATE_SUBSCRIBER_QOS)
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
        self._thread.start()
        self.create_timer(0.5, self._publish_diagnostics)

    # --- inputs -------------------------------------------------------------------------

    def _loop_time(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9 if self.sim_time else time.monotonic()

    def _on_joint_state(self, message: JointState) -> None:
        problem, q = None, None
        try:
            order = [list(message.name).index(name) for name in self.joint_names]
            q = np.array([message.position[index] for index in order], dtype=float)
            problem = vector_problem('joint state', q, len(self.joint_names))
        except (ValueError, IndexError):
            problem = f'joint state lacks the robot joints {list(self.joint_names)}'
        stamp = (time_to_nanoseconds(message.header.stamp) * 1e-9 if self.sim_time
                 else time.monotonic())
        with self._new_state:
            self._inputs.q_problem = problem
            if problem is None:
                self._inputs.q, self._inputs.q_time = q, stamp
            self._new_state.notify()

    def _on_wrench(self, message: WrenchStamped) -> None:
        f, t = message.wrench.force, message.wrench.torque
        wrench = np.array([f.x, f.y, f.z, t.x, t.y, t.z])
        problem = vector_problem('wrench', wrench, 6)
        stamp = (time_to_nanoseconds(message.header.stamp) * 1e-9 if self.sim_time
                 else time.monotonic())
        with self._lock:
            self._inputs.wrench_problem = problem
            if problem is None:
                self._inputs.wrench, self._inputs.wrench_time = wrench, stamp
                self._recent_wrenches.append(wrench)

    def _set_reference(self, reference: ToolReference, source: str) -> None:
        with self._lock:
            self._inputs.reference = reference
            self._inputs.reference_serial += 1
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

    def _on_set_parameters(self, parameters) -> SetParametersResult:
        """Validate a change against the whole configuration before it takes effect."""
        values = current_settings(self, SETTINGS)
        values.update({p.name: list(p.value) if SETTINGS[p.name].length else p.value
                       for p in parameters if p.name in SETTINGS})
        try:
            config = build_config(values, 'hybrid_controller parameters')
        except ValueError as error:
            return SetParametersResult(successful=False, reason=str(error))
        with self._lock:
            self.config = config
            self._requests.append('reconfigure')
        return SetParametersResult(successful=True)

    # --- services -----------------------------------------------------------------------

    def _request(self, what: str) -> None:
        with self._lock:
            self._requests.append(what)

    def _on_start(self, request: Trigger.Request, response: Trigger.Response):
        with self._lock:
            has_reference = self._inputs.reference is not None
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

    def _handle_requests(self, inputs: Inputs, requests: list[str]) -> None:
        deferred = []
        for what in requests:
            if what == 'reconfigure':
                self.law.set_gains(self.config.gains)
                self.law.payload = self.config.payload
                self.monitor = SafetyMonitor(self.config.safety, len(self.joint_names))
            elif what == 'start':
                if inputs.reference is not None and inputs.q is not None:
                    self._start(inputs)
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

    def _start(self, inputs: Inputs) -> None:
        reference = inputs.reference
        self.law.reset(inputs.q)
        tool = self.kinematics.frame_pose(inputs.q)[:3, 3]
        problem = self.monitor.check_reference_step(tool, reference.sample(0.0).position,
                                                    'reference start (from the tool)')
        if problem:
            self._following, self._latched_fault = None, problem
            self.get_logger().error(f'not following: {problem}')
            return
        if self.config.tare_on_start and inputs.wrench is not None:
            with self._lock:
                mean_wrench = np.mean(self._recent_wrenches, axis=0)
            self.law.tare(mean_wrench, inputs.q)
        self._following, self._followed_serial = reference, inputs.reference_serial
        self._reference_time, self._latched_fault, self._held_by_user = 0.0, None, False
        self._previous_reference = None

    def _cycle(self, now: float) -> None:
        with self._lock:
            inputs = Inputs(**vars(self._inputs))
            requests, self._requests = self._requests, []
        self._handle_requests(inputs, requests)
        fault = (inputs.q_problem or inputs.wrench_problem
                 or self.monitor.check_inputs(now, inputs.q, inputs.q_time, inputs.wrench,
                                              inputs.wrench_time, self.config.require_wrench))
        self._cycle_count += 1
        publish_state = self._cycle_count % self.config.state_divider == 0
        # The measured tool pose, once per cycle: published, checked and used by the law.
        base_T_tool = (self.kinematics.frame_pose(inputs.q)
                       if inputs.q is not None and inputs.q_problem is None else None)
        if publish_state and base_T_tool is not None:
            self._publish_tool_pose(base_T_tool)
        self._input_fault = fault
        if fault:
            self._hold(fault, latched=False)
            return
        if self._following is None:
            self._state = ('idle: no reference' if self._latched_fault is None
                           else f'holding: {self._latched_fault}')
            self._adopt_moved_arm(inputs.q)
            if self.sim_time:
                # In lockstep the simulator waits for a command after every state: answer
                # each one, holding where the arm was last commanded (or is).
                self._send(self.law.q_command)
            return
        if self._held_by_user or self._latched_fault:
            self._send(self.law.q_command)
            self._state = 'holding: ' + (self._latched_fault or 'on request')
            return
        sample = self._following.sample(self._reference_time)
        jump = self.monitor.check_reference_step(self._previous_reference, sample.position)
        if jump:
            self._hold(jump, latched=True)
            return
        if inputs.wrench is not None:
            # The limit applies to each raw sample: the filter would delay a hold by cycles.
            excess = self.monitor.check_wrench(self.law.compensated_wrench(
                inputs.wrench, base_T_tool[:3, :3]))
            if excess:
                self._hold(excess, latched=True)
                return
        out = self.law.step(inputs.q, inputs.wrench, Reference(
            sample.position, sample.rotation, sample.velocity,
            force_setpoint=self.config.force_setpoint), base_T_tool)
        self._send(out.q_command)
        if publish_state:
            self._publish_correction(out.correction)
        self._previous_reference = sample.position
        self._reference_time += self.period
        self._state = 'at the reference end' if sample.finished else 'following'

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
        self.command_publisher.publish(Float64MultiArray(data=[float(v) for v in q]))

    def _publish_tool_pose(self, base_T_tool: np.ndarray) -> None:
        message = PoseStamped()
        message.header.frame_id = self.base_frame
        message.header.stamp = self.get_clock().now().to_msg()
        message.pose = matrix_to_pose(base_T_tool)
        self.tool_pose_publisher.publish(message)

    def _publish_correction(self, correction: np.ndarray) -> None:
        message = Vector3Stamped()
        message.header.frame_id = self.base_frame
        message.header.stamp = self.get_clock().now().to_msg()
        message.vector.x, message.vector.y, message.vector.z = map(float, correction)
        self.correction_publisher.publish(message)

    def _run(self) -> None:
        statistics = self._statistics
        last = None
        next_tick = time.monotonic()
        while not self._stop.is_set() and self.context.ok():
            if self.sim_time:
                with self._new_state:
                    # One cycle per new joint state: lockstep with the simulator's steps.
                    stamp = self._inputs.q_time
                    self._new_state.wait_for(lambda: self._inputs.q_time != stamp
                                             or self._stop.is_set(), timeout=0.5)
                now = self._loop_time()
            else:
                delay = next_tick - time.monotonic()
                if delay > 0.0:
                    time.sleep(delay)
                now = time.monotonic()
            started = time.monotonic()
            if last is not None:
                statistics.periods.append(started - last)
            last = started
            if not self.context.ok():
                break  # shutting down: nothing may be published any more
            try:
                self._cycle(now)
            except Exception as error:  # a bug must hold the arm, not kill the loop
                if not self.context.ok():
                    break  # the context went down during the cycle: shutting down
                self.get_logger().error(f'control cycle failed: {error!r}')
                self._following = None
                self._latched_fault = f'control cycle failed: {error!r}'
                self._state = f'holding: {self._latched_fault}'
            compute = time.monotonic() - started
            statistics.computes.append(compute)
            statistics.cycles += 1
            if len(statistics.periods) > 2 * WINDOW:
                del statistics.periods[:WINDOW], statistics.computes[:WINDOW]
            if not self.sim_time:
                next_tick += self.period
                if time.monotonic() > next_tick:
                    statistics.overruns += 1
                    if time.monotonic() - next_tick > 0.1:
                        next_tick = time.monotonic()  # far behind: resync, no burst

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
        with self._new_state:
            self._new_state.notify_all()
        self._thread.join(timeout=1.0)
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return run_node(HybridControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
