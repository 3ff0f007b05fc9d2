"""The controller's real-time loop: a thread of its own, never an executor callback.

Each cycle it takes the newest inputs (`loop_inputs.py`), acts on the requests the
executor's callbacks handed over (`loop_state.py`), checks safety (`safety.py`), runs the
control law (`control_law.py`) on the reference and sends the joint command
(`loop_outputs.py`). It runs on a monotonic-clock schedule at `loop.rate_hz`; with
`use_sim_time` it steps once per new `/joint_states` instead, so in the simulator's fast
mode it runs in lockstep with the physics, at whatever speed the machine allows, and sets
the node's clock to each state's stamp (the node does not hear /clock).

The real-time settings (`loop.realtime_priority`, `loop.cpu`, `loop.cpu_dma_latency_us`;
docs/HYBRID_CONTROLLER.md) put the loop, the state publisher and the executor's thread
under SCHED_FIFO in that order, the loop on a CPU of its own, and the CPUs' idle states
within a wake-up latency.
"""

from __future__ import annotations

import gc
import math
import re
import sys
import threading
import time

import numpy as np
from rclpy.clock_type import ClockType
from rclpy.time import Time

from belt_common.kinematics import Kinematics
from belt_common.parameter_schema import Params
from belt_common.realtime import CpuLatencyRequest, request_cpu, request_realtime_priority
from hybrid_controller.control_law import HybridControlLaw, Reference
from hybrid_controller.controller_config import control_gains, payload, safety_limits
from hybrid_controller.loop_inputs import LoopInputs
from hybrid_controller.loop_outputs import LoopOutputs
from hybrid_controller.loop_state import LoopStateMachine, Request, Requests
from hybrid_controller.loop_statistics import LoopStatistics
from hybrid_controller.reference import ToolReference
from hybrid_controller.safety import SafetyMonitor

IDLE_RESYNC_ANGLE = 0.02  # rad: far more than the servo's tracking error while holding
# How long a thread waiting for the GIL lets its holder run before it asks for it (CPython's
# default is 5 ms). Whatever thread holds it when the loop wakes (the executor publishing
# diagnostics, say) makes the loop wait: at most about this long.
GIL_SWITCH_INTERVAL = 1e-4  # s
LOCKSTEP_WAIT = 0.5  # s without a joint state after which a lockstep cycle runs anyway
STEP_INPUTS_WAIT = 0.2  # s a lockstep cycle waits for its step's wrench and guidance force


class ControlLoop:
    """The loop thread and what it owns: the law, the safety monitor, the state machine
    and the timing statistics. Build it on the thread that spins the executor."""

    def __init__(self, config: Params, kinematics: Kinematics, inputs: LoopInputs,
                 outputs: LoopOutputs, clock, context, logger, sim_time: bool) -> None:
        self.config = config  # the node's parameters, replaced whole by `reconfigure`
        self.force_setpoint = np.array(config.task.force_setpoint)
        self.kinematics = kinematics
        self.inputs, self.outputs = inputs, outputs
        self.period = 1.0 / config.loop.rate_hz
        self.law = HybridControlLaw(kinematics, control_gains(config), self.period,
                                    payload(config))
        self.monitor = SafetyMonitor(safety_limits(config), len(kinematics.config.joint_names))
        self.requests = Requests()
        self.machine = LoopStateMachine()
        self.statistics = LoopStatistics()
        self.sim_time = sim_time
        self._clock, self._context, self._logger = clock, context, logger
        self._cycle_count = 0
        self._cycled_stamp_ns = -1  # sim time: the stamp of the state last cycled on
        self._last_logged: dict[str, float] = {}
        self._cpu_latency = CpuLatencyRequest(config.loop.cpu_dma_latency_us)
        # The executor's thread: below the loop and the state publisher, but above every
        # normal thread: preempted while it holds the GIL, it would stall the loop.
        for refused in (self._cpu_latency.refused,
                        request_realtime_priority(config.loop.realtime_priority - 2)):
            if refused:
                logger.warn(refused)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name='control_loop', daemon=True)

    def start(self) -> None:
        self._thread.start()
        # Just below the loop: above every normal thread (which could keep it from running
        # while it holds the GIL the loop needs), never ahead of the loop itself.
        self.outputs.start(self.config.loop.realtime_priority - 1)

    def reconfigure(self, config: Params) -> None:
        """New validated parameters: the flags at once, gains and limits next cycle."""
        self.config = config
        self.requests.put(Request.RECONFIGURE)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)
        self.outputs.close()
        self._cpu_latency.close()

    # --- scheduling -----------------------------------------------------------------------

    def _run(self) -> None:
        for refused in (request_realtime_priority(self.config.loop.realtime_priority),
                        request_cpu(self.config.loop.cpu)):
            if refused:
                self._logger.warn(f'control loop: {refused}')
        # The modules and the node are built: move their objects out of the garbage
        # collector's view, or a full collection in the loop would walk all of them (40 ms).
        gc.freeze()
        sys.setswitchinterval(GIL_SWITCH_INTERVAL)
        statistics, inputs, outputs = self.statistics, self.inputs, self.outputs
        last = None
        next_tick = time.monotonic()
        while not self._stop.is_set() and self._context.ok():
            if self.sim_time:
                # One cycle per new joint state: lockstep with the simulator's steps (after
                # LOCKSTEP_WAIT without one the cycle runs anyway, and holds on the stale
                # state).
                waited_until = time.monotonic() + LOCKSTEP_WAIT
                while not self._stop.is_set() and time.monotonic() < waited_until:
                    if inputs.wait_for_joint_state(0.05):
                        break
                now = self._clock.now().nanoseconds * 1e-9
            else:
                delay = next_tick - time.monotonic()
                if delay > 0.0:
                    time.sleep(delay)
                now = time.monotonic()
            started = time.monotonic()
            period = None if last is None else started - last
            last = started
            if not self._context.ok():
                break  # shutting down: nothing may be published any more
            stepped = False
            try:
                stepped = self._cycle(now)
            except Exception as error:  # a bug must hold the arm, not kill the loop
                if not self._context.ok():
                    break  # the context went down during the cycle: shutting down
                self._logger.error(f'control cycle failed: {error!r}')
                self.machine.drop(f'control cycle failed: {error!r}')
            outputs.wake()  # the state publisher, once per cycle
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

    # --- one cycle ------------------------------------------------------------------------

    def _cycle(self, now: float) -> bool:
        """One cycle of the loop; whether the law stepped (False: idle or holding)."""
        inputs, machine, outputs = self.inputs, self.machine, self.outputs
        if self.sim_time:
            inputs.take_step(STEP_INPUTS_WAIT)
            if inputs.q_time is not None:
                if inputs.q_stamp_ns == self._cycled_stamp_ns:
                    # No new state (none within LOCKSTEP_WAIT, or the same one offered
                    # again): it has had its command. One command per state: an extra one
                    # would be taken for the next state's.
                    return False
                self._cycled_stamp_ns = inputs.q_stamp_ns
                self._clock.set_ros_time_override(
                    Time(nanoseconds=inputs.q_stamp_ns, clock_type=ClockType.ROS_TIME))
                now = inputs.q_time  # the step's time: the same cycle however late it runs
        else:
            inputs.take()
        if self.requests.pending:  # (an unlocked peek: the callbacks only ever add to it)
            self._handle_requests(*self.requests.take())
        fault = inputs.problem(now, self.monitor, self.config.loop.require_wrench)
        self._cycle_count += 1
        publish_state = self._cycle_count % self.config.loop.state_divider == 0
        stamp = (inputs.q_stamp_ns if self.sim_time and inputs.q_time is not None
                 else self._stamp_ns()) if publish_state else 0
        # The measured tool pose, once per cycle: published, checked and used by the law.
        base_T_tool = (self.kinematics.frame_pose(inputs.q)
                       if inputs.q is not None and inputs.q_problem is None else None)
        if publish_state and base_T_tool is not None:
            outputs.queue_tool_pose(stamp, base_T_tool)
        machine.input_fault = fault
        if fault:
            self._hold(fault, latched=False)
            return False
        if machine.following is None:
            machine.idle()
            self._adopt_moved_arm(inputs.q, inputs.q_at_rest)
            if self.sim_time:
                # In lockstep the simulator waits for a command after every state: answer
                # each one, holding where the arm was last commanded (or is).
                outputs.send(self.law.q_command)
            return False
        if machine.held:
            outputs.send(self.law.q_command)
            machine.stand_still()
            return False
        if machine.before_start(now):
            # Not begun yet: as idle (a reference that arrived just before the reset state
            # must not keep the arm where it was before the reset).
            self._adopt_moved_arm(inputs.q, inputs.q_at_rest)
            outputs.send(self.law.q_command)
            return False
        if machine.starting_now():
            self._begin()
        sample = machine.following.sample(machine.reference_time)
        jump = self.monitor.check_reference_step(machine.previous_position, sample.position)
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
            force_setpoint=self.force_setpoint), base_T_tool,
            inputs.guidance_force(now, base_T_tool, self.config.safety.wrench_timeout),
            external)
        outputs.send(out.q_command)
        if publish_state:
            outputs.queue_correction(stamp, out.correction)
        machine.advance(sample.position, sample.finished, self.period)
        return True

    def _handle_requests(self, requests: list[Request], reference: ToolReference | None,
                         start_time: float | None) -> None:
        machine = self.machine
        deferred = []
        for request in requests:
            if request is Request.RECONFIGURE:
                self.law.set_gains(control_gains(self.config))
                self.law.payload = payload(self.config)
                self.monitor = SafetyMonitor(safety_limits(self.config), self.monitor.dof)
                self.force_setpoint = np.array(self.config.task.force_setpoint)
            elif request is Request.START:
                if reference is not None and self.inputs.q is not None:
                    self._start(reference, start_time)
                else:
                    deferred.append(request)  # a reference before the first joint state
            elif request is Request.STOP:
                machine.stop()
            elif request is Request.HOLD:
                machine.hold()
            elif request is Request.RESUME:
                machine.resume()
                self.law.reset_filter()  # readings from before the hold are stale
        if deferred:
            self.requests.put_back(deferred)

    def _start(self, reference: ToolReference, start_time: float | None) -> None:
        inputs = self.inputs
        if self.law.q_command is None:
            self.law.reset(inputs.q)
        # Until it begins (_begin: at once, or at its stamp) the arm holds where it was
        # commanded: a reference's arrival, whenever the middleware delivers it, changes
        # nothing the arm does.
        tool = self.kinematics.frame_pose(inputs.q)[:3, 3]
        problem = self.monitor.check_reference_step(tool, reference.sample(0.0).position,
                                                    'reference start (from the tool)')
        if problem:
            self.machine.drop(problem)
            self._logger.error(f'not following: {problem}')
            return
        self.machine.start(reference, start_time)
        if start_time is None:
            self._begin()

    def _begin(self) -> None:
        """The first cycle along the reference: the law from the arm as it is now, the
        wrench's bias from the readings just before (a reference stamped ahead starts here,
        at its stamp, not when it arrived)."""
        inputs = self.inputs
        self.law.reset(inputs.q)
        if self.config.loop.tare_on_start and inputs.wrench is not None:
            self.law.tare(np.mean(inputs.recent_wrenches, axis=0), inputs.q)

    def _adopt_moved_arm(self, q: np.ndarray, at_rest: bool) -> None:
        """While idle, an arm far from its last command was moved or reset from outside
        (the simulator's `~/reset`, the pendant's freedrive): hold it where it now is
        instead of driving it back. So is one placed somewhere, at rest to the last bit
        (a reset near the last command: held where it was placed, not where the last
        command happened to be, the same whatever came before)."""
        if self.law.q_command is None:
            self.law.reset(q)  # the first state: hold the arm here (echoing it would creep)
            return
        moved = float(np.max(np.abs(q - self.law.q_command)))
        if at_rest and moved > 0.0:
            self.law.reset(q)
            self._logger.info(f'the arm was placed {moved:.2e} rad from the last command '
                              '(reported at rest); holding it there')
        elif moved > IDLE_RESYNC_ANGLE:
            self.law.reset(q)
            self._logger.info(f'idle: the arm moved {moved:.3f} rad from the last '
                              'command; holding it where it is')

    def _hold(self, reason: str, latched: bool) -> None:
        # Log each kind of fault when it starts, then at most once a second: input faults
        # come and go with the machine's load.
        kind = re.sub(r'[-+\d.]+', '#', reason)  # the reason without its numbers
        now = time.monotonic()
        if latched or now - self._last_logged.get(kind, -np.inf) > 1.0:
            self._last_logged[kind] = now
            if latched:
                self._logger.error(f'holding until ~/start or ~/hold false: {reason}')
            else:
                self._logger.warn(f'holding: {reason}')
        self.machine.fault(reason, latched)
        if self.law.q_command is not None and self.machine.following is not None:
            self.outputs.send(self.law.q_command)  # stay where the arm was commanded to be

    def _stamp_ns(self) -> int:
        """Now on the node's ROS clock (ns): the system clock, or /clock with use_sim_time."""
        return self._clock.now().nanoseconds if self.sim_time else time.time_ns()
