"""Node `hybrid_controller`: the 500 Hz hybrid position/force controller.

A dedicated thread runs the control law (`control_law.py`) on a monotonic-clock schedule
(never an executor timer; `control_loop.py`): each cycle it takes the newest
`/joint_states` and wrist wrench itself, as CDR bytes, from subscriptions of a second node,
`hybrid_controller_loop`, that no executor spins (`loop_inputs.py`); samples the
reference, checks safety (`safety.py`) and sends joint position targets to the UR ROS 2
driver's `/forward_position_controller/commands`; a second thread publishes the tool pose
and correction it queues (`loop_outputs.py`). This node's executor keeps the reference,
services, parameters and diagnostics. The real-time settings (`loop.realtime_priority`,
`loop.cpu`, `loop.cpu_dma_latency_us`; docs/HYBRID_CONTROLLER.md) put the three threads
under SCHED_FIFO in that order, the loop on a CPU of its own, and the CPUs' idle states
within a wake-up latency. With `use_sim_time` the loop steps once per new `/joint_states`
instead, so in the simulator's fast mode it runs in lockstep with the physics, at whatever
speed the machine allows; the node's clock is then the stamp of the newest joint state the
loop took (the sim stamps each step's state with its sim time, as it does that step's
/clock), and the node does not hear /clock itself, which would wake its executor 500 times
a sim second.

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
reference jump stays held until `~/start` or `~/hold false` (`loop_state.py`).
"""

from __future__ import annotations

import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, Vector3Stamped
from nav_msgs.msg import Path
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import JointTrajectory

from belt_common.answering_node import AnsweringNode
from belt_common.kinematics import Kinematics
from belt_common.messages import (
    joint_path_from_message,
    pose_times,
    pose_to_matrix,
    time_to_nanoseconds,
)
from belt_common.node_main import run_node
from belt_common.parameter_schema import Params
from belt_common.parameters import NodeParameters
from belt_common.qos import COMMAND_QOS, LATCHED_QOS, STATE_PUBLISHER_QOS
from hybrid_controller.control_loop import ControlLoop
from hybrid_controller.controller_config import NODE, PACKAGE, checked, guidance_topic
from hybrid_controller.loop_inputs import LoopInputs
from hybrid_controller.loop_outputs import LoopOutputs
from hybrid_controller.loop_state import LoopState, Request
from hybrid_controller.reference import ToolReference

COMMAND_TOPIC = '/forward_position_controller/commands'
MAX_START_DELAY = 10.0  # s a reference's stamp may lie ahead of this node's clock
DIAGNOSTICS_PERIOD = 1.0  # s, diagnostic_updater's default


class HybridControllerNode(AnsweringNode):

    def __init__(self) -> None:
        super().__init__(NODE)
        # A change is checked against the whole configuration (on-set) and handed to the
        # loop once accepted (post-set, _reconfigure).
        self.parameters = NodeParameters(self, PACKAGE, NODE, checked, self._reconfigure)
        self.config: Params = self.parameters.config
        self.kinematics = Kinematics()
        self.joint_names = self.kinematics.config.joint_names
        self.base_frame = self.kinematics.config.base_frame
        sim_time = bool(self.get_parameter('use_sim_time').value)
        if sim_time:
            self.forgo_clock_topic()  # the loop sets the clock (the module's docstring)

        outputs = LoopOutputs(
            self.create_publisher(Float64MultiArray, COMMAND_TOPIC, COMMAND_QOS),
            self.create_publisher(PoseStamped, '~/tool_pose', STATE_PUBLISHER_QOS),
            self.create_publisher(Vector3Stamped, '~/correction', STATE_PUBLISHER_QOS),
            len(self.joint_names), self.base_frame, self.context, self.get_logger())
        self.diagnostics_publisher = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.inputs = LoopInputs(self.context, self.joint_names, self.config.topics.wrench,
                                 guidance_topic(self.config), self.base_frame,
                                 self.kinematics.config.tool_frame, sim_time, self.get_logger())
        # This thread, which spins the executor, builds the loop: its real-time settings.
        self.loop = ControlLoop(self.config, self.kinematics, self.inputs, outputs,
                                self.get_clock(), self.context, self.get_logger(), sim_time)
        if self.config.topics.reference_type == 'trajectory':
            self.create_subscription(JointTrajectory, self.config.topics.reference,
                                     self._on_trajectory, LATCHED_QOS)
        else:
            self.create_subscription(Path, self.config.topics.reference, self._on_path,
                                     LATCHED_QOS)
        self.create_service(Trigger, '~/start', self._on_start)
        self.create_service(Trigger, '~/stop', self._on_stop)
        self.create_service(SetBool, '~/hold', self._on_hold)
        self.loop.start()
        self.create_timer(DIAGNOSTICS_PERIOD, self._publish_diagnostics)

    # --- reference ----------------------------------------------------------------------

    def _start_time(self, stamp) -> float | None:
        """When a reference stamped `stamp` starts, on the loop's clock (None: at once).

        As a JointTrajectory's header says (ROS convention, also taken for a Path): a stamp
        in the future is when to begin; zero, or one in the past, is now. A stamp further
        ahead than MAX_START_DELAY is another clock's (a planner on wall time driving a
        sim-time controller): at once, with a warning."""
        stamp_s = time_to_nanoseconds(stamp) * 1e-9
        ahead = stamp_s - self.get_clock().now().nanoseconds * 1e-9
        if stamp_s == 0.0 or ahead <= 0.0:
            return None
        if ahead > MAX_START_DELAY:
            self.get_logger().warn(f'reference stamped {ahead:.1f} s ahead of this node\'s '
                                   'clock (another clock\'s?): following it at once')
            return None
        return stamp_s if self.loop.sim_time else time.monotonic() + ahead

    def _set_reference(self, reference: ToolReference, source: str, stamp) -> None:
        start_time = self._start_time(stamp)
        self.loop.requests.put_reference(reference, start=self.config.loop.auto_start,
                                         start_time=start_time)
        when = '' if start_time is None else f', starting at {start_time:.3f} s'
        self.get_logger().info(f'new reference from {source}: {len(reference.times)} poses, '
                               f'{reference.duration:.2f} s{when}')

    def _on_trajectory(self, message: JointTrajectory) -> None:
        try:
            path = joint_path_from_message(message, self.joint_names)
            reference = ToolReference.from_joint_path(path, self.kinematics)
        except ValueError as error:
            self.get_logger().error(f'rejecting trajectory reference: {error}')
            return
        self._set_reference(reference, self.config.topics.reference, message.header.stamp)

    def _on_path(self, message: Path) -> None:
        try:
            if not message.poses:
                raise ValueError('path has no poses')
            if message.header.frame_id and message.header.frame_id != self.base_frame:
                raise ValueError(f'path is in {message.header.frame_id!r}, not {self.base_frame!r}')
            times = pose_times(message)  # the same numbers whatever the absolute stamps
            poses = np.array([pose_to_matrix(p.pose) for p in message.poses])
            reference = ToolReference.from_poses(times, poses)
        except ValueError as error:
            self.get_logger().error(f'rejecting path reference: {error}')
            return
        if len(message.poses) > 1 and reference.duration <= 0.0:
            self.get_logger().error('rejecting path reference: poses are not time-stamped')
            return
        self._set_reference(reference, self.config.topics.reference, message.header.stamp)

    # --- parameters ---------------------------------------------------------------------

    def _reconfigure(self, config: Params) -> None:
        self.config = config
        self.loop.reconfigure(config)

    # --- services -----------------------------------------------------------------------

    def _on_start(self, request: Trigger.Request, response: Trigger.Response):
        if self.loop.requests.reference is None:
            response.message = 'no reference received yet'
            return response
        self.loop.requests.put(Request.START)
        response.success, response.message = True, 'following the latest reference'
        return response

    def _on_stop(self, request: Trigger.Request, response: Trigger.Response):
        self.loop.requests.put(Request.STOP)
        response.success, response.message = True, 'stopped; holding position'
        return response

    def _on_hold(self, request: SetBool.Request, response: SetBool.Response):
        self.loop.requests.put(Request.HOLD if request.data else Request.RESUME)
        response.success = True
        response.message = 'holding' if request.data else 'resuming'
        return response

    # --- diagnostics --------------------------------------------------------------------

    def _publish_diagnostics(self) -> None:
        summary = self.loop.statistics.summary(self.loop.period)
        machine = self.loop.machine
        state, reason = machine.state, machine.reason  # (the loop writes a reason first)
        status = DiagnosticStatus(name='hybrid_controller: loop', hardware_id='hybrid_controller',
                                  message=state.text(reason))
        status.level = (DiagnosticStatus.WARN if state is LoopState.HOLDING
                        else DiagnosticStatus.OK)
        status.values = [KeyValue(key=key, value=f'{value:.6g}') for key, value in summary.items()]
        status.values.append(KeyValue(key='hold_reason', value=machine.hold_reason()))
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self.diagnostics_publisher.publish(array)

    def destroy_node(self) -> None:
        self.loop.close()
        self.inputs.destroy()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return run_node(HybridControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
