"""Node `sim`: the PyBullet world behind the UR ROS 2 driver's topics, with the belt.

Speaks the UR driver's interface (`/joint_states`, `/force_torque_sensor_broadcaster/wrench`,
`/forward_position_controller/commands`) plus the simulation's own topics and services
(docs/SIM_BRIDGE.md). The physics runs on a dedicated thread, in one of two time modes:

- `real_time`: paced to the wall clock at the physics rate, as a real UR10e is;
- `fast`: as fast as the machine allows, in lockstep with the controller. After publishing
  the state of step k (on /clock, /joint_states, the wrench and the belt state), the sim
  waits up to `lockstep_timeout` for a command; the first one to arrive is applied at step
  k+1. When none comes in time it steps on with the last command and counts a miss. With no
  publisher on the command topic at all it free-runs without waiting. A person's push
  (`/human/wrench`) stamped t is applied at the first step at or after t + `human_delay`
  (one stamped before the last reset's state is dropped: the episode before's);
  once pushes come after a reset, the sim waits (up to `lockstep_timeout`) for the push that
  is due before each step, so the same pushes land on the same steps however fast each
  process runs. A recorder that reports its progress (`recorder_progress_topic`) is waited
  for too, when it is more than `recorder_window` of sim time behind (`recorder_hold.py`):
  it slows the lockstep down instead of losing messages.

The physics thread takes the controller's commands itself (`belt_common.inbox`), in both
modes; the node's executor keeps the services, the pushes and the recorder's progress.

An episode's events can be put on sim time in advance (`schedule.release_at`,
`schedule.hold_at`): the gripper lets go, and the sim stops stepping (so `~/evaluate` sees
that instant), at those steps exactly, not whenever a client's service call gets through.
Holding, it says so once on `/sim/held` (latched, the sim time it holds at), so a client
waits for the episode's end without hearing every /clock. With `hold_until_reset` it takes
no step before the first `~/reset`: in fast mode it offers its start state as after a reset
and, once a controller has answered it (the two in lockstep), holds at sim time 0 and says
so the same way; in real time it holds at once. A client that resets before each episode,
as the experiment's cells do, gets no steps that nobody uses (which would take the CPU from
another cell still starting).
"""

from __future__ import annotations

import json
import threading
import time

import numpy as np
from geometry_msgs.msg import WrenchStamped
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool, Trigger

from belt_common.answering_node import AnsweringNode
from belt_common.inbox import Inbox
from belt_common.messages import (
    seconds_to_nanoseconds,
    time_message,
    time_to_nanoseconds,
)
from belt_common.node_main import run_node
from belt_common.parameters import NodeParameters
from belt_common.qos import COMMAND_QOS, LOCKSTEP_QOS
from sim_bridge.markers import belt_markers
from sim_bridge.pushes import PushQueue
from sim_bridge.recorder_hold import RecorderHold
from sim_bridge.sim_config import NODE, PACKAGE, checked, randomisation, sensor_noise
from sim_bridge.sim_publications import (
    COMMAND_TOPIC,
    HUMAN_WRENCH_TOPIC,
    RealTimeFactor,
    SimPublishers,
    latched_messages,
    physics_diagnostics,
    recorder_statistics,
)
from sim_bridge.state_writer import StepStateWriter
from sim_bridge.truth import nominal_truth, sample_truth
from sim_bridge.world import SimWorld

PUBLISHER_CHECK_PERIOD = 250  # steps between looks for a controller on the command topic
NO_CONTROLLER_WAIT = 1.0      # s a reset waits for a first command with no controller around
REOFFER_AFTER = 1.0           # s without a first command after which the reset state goes again


class SimNode(AnsweringNode):

    def __init__(self) -> None:
        super().__init__(NODE)
        self.parameters = NodeParameters(self, PACKAGE, NODE, checked)
        config = self.parameters.config
        self.time_mode = config.time_mode
        world = SimWorld(timestep=1.0 / config.rate_hz, gui=config.gui,
                         with_belt=config.with_belt, noise=sensor_noise(config))
        self.world = world
        world.reset(self._truth_from_parameters())
        self.joint_names = list(world.robot_config.joint_names)
        self._lower = world.robot_config.urdf_limits.lower
        self._upper = world.robot_config.urdf_limits.upper

        self.publications = SimPublishers(self)
        self._announced_hold_ns = -1  # sim time of the last hold said on /sim/held
        # Taken by the physics thread itself (belt_common.inbox), not by the executor.
        self._commands = Inbox(self)
        self._commands.subscribe(Float64MultiArray, COMMAND_TOPIC, COMMAND_QOS, self._on_command)
        self.create_subscription(WrenchStamped, HUMAN_WRENCH_TOPIC, self._on_human_wrench,
                                 LOCKSTEP_QOS)
        self._recorder_hold = RecorderHold(seconds_to_nanoseconds(config.recorder_window),
                                           config.recorder_timeout)
        if config.recorder_progress_topic and self.time_mode == 'fast':
            self.create_subscription(
                Clock, config.recorder_progress_topic, lambda message: self._recorder_hold.report(
                    message.clock.sec * 1_000_000_000 + message.clock.nanosec), COMMAND_QOS)
        self.create_service(Trigger, '~/reset', self._on_reset)
        self.create_service(Trigger, '~/evaluate', self._on_evaluate)
        self.create_service(SetBool, '~/grasp', self._on_grasp)

        self._world_lock = threading.Lock()   # the world: physics thread vs services
        self._input_lock = threading.Lock()   # pending inputs from callbacks
        self._pending_command: np.ndarray | None = None
        self._answered = True      # the last published state's command has come
        self._stale_answers = 0    # commands still to come for states from before a reset
        self._discarded_command: np.ndarray | None = None  # the last one taken for stale
        # Sim times here are integer ns: a comparison must come out the same in every
        # episode, at whatever sim time it runs.
        self._pushes = PushQueue(lockstep=self.time_mode == 'fast')
        self._step_ns = seconds_to_nanoseconds(world.timestep)
        self._total_steps = 0                 # sim steps since start: /clock never runs back
        self._reset_ns = 0                    # sim ns of the last reset's state
        self._stats = {'lockstep_misses': 0, 'human_lockstep_misses': 0,
                       'commands_applied': 0, 'commands_rejected': 0, 'human_wrenches': 0,
                       'resets': 0}
        self._controller_present = False
        self._real_time_factor = RealTimeFactor(world.timestep)
        self._state_writer = StepStateWriter(self.joint_names, world.robot_config.tool_frame,
                                             world.robot_config.base_frame)
        self._state: dict[str, bytes] = {}  # the state published last, as CDR bytes by topic
        # hold_until_reset, fast mode: the start state waits for a controller's first
        # command, as a reset's does (_run), and the sim holds from then until the first reset.
        self._hold_for_command = self.time_mode == 'fast' and config.hold_until_reset
        self._published_resets = 0  # the resets before the state published last
        self._publish_latched()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name='physics', daemon=True)
        self._thread.start()
        self.create_timer(1.0, self._publish_diagnostics)
        self.get_logger().info(
            f'simulating the UR10e at {config.rate_hz:.0f} Hz ({self.time_mode}), belt '
            f'{"on" if world.belt is not None else "off"}, truth seed {world.truth.seed}')

    # --- parameters ----------------------------------------------------------------------
    def _truth_from_parameters(self):
        config = self.parameters.config
        board = self.world.nominal_board
        return (nominal_truth(board) if config.seed < 0
                else sample_truth(board, config.seed, randomisation(config)))

    # --- inputs --------------------------------------------------------------------------
    def _on_command(self, message: Float64MultiArray) -> None:
        command = np.asarray(message.data, dtype=float)
        if command.shape != (len(self.joint_names),) or not np.all(np.isfinite(command)):
            self._reject(f'ignoring command {list(message.data)}: needs '
                         f'{len(self.joint_names)} finite joint positions; holding the last one')
            return
        if np.any(command < self._lower) or np.any(command > self._upper):
            self._reject(f'ignoring command outside the joint limits: {command.tolist()}; '
                         'holding the last one')
            return
        with self._input_lock:
            self._answered = True
            if self._stale_answers:
                # The controller's answer to the state before a reset: step 1 of the
                # episode is the answer to the reset state's, whenever this one came.
                self._stale_answers -= 1
                self._discarded_command = command
                return
            self._pending_command = command
        self._controller_present = True  # a command proves it: lockstep from now on

    def _reject(self, text: str) -> None:
        self._stats['commands_rejected'] += 1
        self.get_logger().warn(text, throttle_duration_sec=1.0)  # (a reply all the same)

    def _on_human_wrench(self, message: WrenchStamped) -> None:
        force, torque = (np.array([vector.x, vector.y, vector.z]) for vector in
                         (message.wrench.force, message.wrench.torque))
        if not (np.all(np.isfinite(force)) and np.all(np.isfinite(torque))):
            self.get_logger().warn('ignoring /human/wrench with NaN', throttle_duration_sec=1.0)
            return
        frame = message.header.frame_id
        config = self.world.robot_config
        if frame in ('', config.base_frame):
            rotation = np.eye(3)
        elif frame == config.tool_frame:
            with self._world_lock:
                rotation = self.world.tool_pose()[:3, :3]
        else:
            self.get_logger().warn(f"ignoring /human/wrench in frame {frame!r}: use "
                                   f"'{config.base_frame}' or '{config.tool_frame}'",
                                   throttle_duration_sec=1.0)
            return
        if self.time_mode == 'fast':
            stamp = time_to_nanoseconds(message.header.stamp)
            due = stamp + seconds_to_nanoseconds(self.parameters.config.human_delay)
        else:  # stamped on another clock: due at once
            stamp = due = self._total_steps * self._step_ns
        if self._pushes.add(stamp, due, rotation @ force, rotation @ torque):
            self._stats['human_wrenches'] += 1

    # --- services ------------------------------------------------------------------------
    def _on_reset(self, request, response):
        try:
            truth = self._truth_from_parameters()
        except ValueError as error:
            response.success, response.message = False, str(error)
            return response
        with self._world_lock:
            self.world.reset(truth)
            self._stats['resets'] += 1
            self._stats['lockstep_misses'] = self._stats['human_lockstep_misses'] = 0
            self._recorder_hold.reset_statistics()
            self._hold_for_command = self.time_mode == 'fast'
            self._controller_present = self.count_publishers(COMMAND_TOPIC) > 0
            # The reset state gets a time of its own: one step on from the last state.
            self._total_steps += 1
            reset_time = self._total_steps * self._step_ns * 1e-9  # as its stamp says it
            with self._input_lock:
                self._pending_command = None
                self._stale_answers = 0 if self._answered else 1
                self._discarded_command = None
                self._reset_ns = self._total_steps * self._step_ns
            self._pushes.reset(self._reset_ns)
        self._commands.wake()  # end a lockstep wait on a state from before the reset
        self._publish_latched()
        response.success = True
        # The sim time of the episode's first state: in fast mode /joint_states carries it.
        response.message = json.dumps({'truth': truth.to_dict(), 'sim_time_s': reset_time})
        self.get_logger().info(f'reset: truth seed {truth.seed}')
        return response

    def _on_evaluate(self, request, response):
        with self._world_lock:
            metrics = self.world.evaluate(self.parameters.config.tension_limit)
        metrics['lockstep_misses'] = self._stats['lockstep_misses']
        metrics['human_lockstep_misses'] = self._stats['human_lockstep_misses']
        metrics.update(recorder_statistics(self._recorder_hold))
        metrics['time_mode'] = self.time_mode
        response.success = bool(metrics['success'])
        response.message = json.dumps(metrics)
        return response

    def _on_grasp(self, request, response):
        with self._world_lock:
            if request.data:
                response.success = self.world.grasp()
                response.message = ('holding the belt' if response.success else
                                    'no belt within reach of the gripper')
            else:
                self.world.release()
                response.success, response.message = True, 'released'
        return response

    # --- physics thread ------------------------------------------------------------------
    def _run(self) -> None:
        period = self.world.timestep
        fast = self.time_mode == 'fast'
        next_tick = time.monotonic()
        while not self._stop.is_set():
            try:
                held_ns = self._held_at()
                if held_ns is not None:
                    self._announce_held(held_ns)
                    self._stop.wait(0.01)  # until the next reset
                    continue
                self._commands.take()  # what came since the last wait
                stepped = self._publish_state()
            except Exception:  # noqa: BLE001  (publishing after shutdown: just stop)
                if not self.context.ok():
                    return
                raise
            if fast and not stepped:
                self._wait_for_first_command()
            elif fast:
                self._lockstep()
                self._wait_for_push()
                # Before the next step: a recorder too far behind is waited for.
                next_step_ns = (self._total_steps + 1) * self._step_ns
                self._recorder_hold.wait(next_step_ns, self._stop)
            else:
                next_tick += period
                delay = next_tick - time.monotonic()
                if delay > 0.0:
                    time.sleep(delay)
                elif delay < -0.1:
                    next_tick = time.monotonic()  # fell far behind (e.g. suspended): resync

    def _wait_for_first_command(self) -> None:
        """Fast mode, the state just published a reset's (or, with hold_until_reset, the
        start's): wait for the first command, which decides the next step, however long the
        controller takes to see that state. A reset meanwhile ends the wait: its own state
        goes out next, and is waited on."""
        def reset_since() -> bool:
            return self._stats['resets'] != self._published_resets
        alone_since = offered = time.monotonic()
        while not self._stop.is_set() and not reset_since():
            arrived = self._commands.wait(0.1)
            with self._input_lock:
                commanded = self._pending_command is not None
            if commanded:
                break
            if arrived:
                # The reset's wake-up itself (or a refused command), not the first command:
                # keep waiting for that one.
                continue
            if time.monotonic() - offered < REOFFER_AFTER:
                continue
            # A controller that joined after the state went out has not seen it: offer it
            # again (the same messages, the same stamp). Not sooner: a controller that did
            # see it, only slowly, would answer it twice.
            offered = time.monotonic()
            with self._input_lock:
                self._stale_answers = 0  # none is coming any more
                if self._discarded_command is not None:
                    # It was the reset state's answer after all (the state before had been
                    # lost on its way to the controller).
                    self._pending_command = self._discarded_command
                    break
            self._send_state()
            if self.count_publishers(COMMAND_TOPIC) > 0:
                alone_since = time.monotonic()
            elif (time.monotonic() - alone_since > NO_CONTROLLER_WAIT
                  and not self._holding_until_reset()):
                break  # nobody to wait for: free-run
        with self._world_lock:
            if not reset_since():  # else the new reset's state is still to be answered
                self._hold_for_command = False

    def _publish_state(self) -> bool:
        """Step the world (unless holding at a reset) and publish its state; True if stepped."""
        world = self.world
        with self._world_lock:
            self._published_resets = self._stats['resets']  # the state's reset
            step = not self._hold_for_command
            if step:
                self._apply_inputs()
                healthy = world.fault is None
                world.step()
                self._total_steps += 1
                if healthy and world.fault is not None:
                    self.get_logger().error(f'simulation fault: {world.fault}; the belt is '
                                            'stopped until the next reset')
            sim_ns = self._total_steps * self._step_ns
            with self._input_lock:
                # A lockstep controller answers each state; a reset from now on knows an
                # answer to this one is on its way (taken with the state, in the world's lock).
                self._answered = False
            reading = world.joints()
            measured = world.wrench()
            handle_force = world.handle_force()
            belt = world.belt
            belt_values = (None if belt is None else
                           (belt.elongation(), world.elongation_rate, belt.tension()))
            markers = (belt_markers(belt, world.robot_config.base_frame)
                       if belt is not None and self._markers_due() else None)
        stamp_ns = sim_ns if self.time_mode == 'fast' else self.get_clock().now().nanoseconds
        self._state = self._state_writer.write(sim_ns, stamp_ns, reading.position,
                                               reading.velocity, reading.effort, measured,
                                               handle_force, belt_values)
        if markers is not None:
            self.publications.markers.publish(markers)
        self._send_state()
        return step

    def _send_state(self) -> None:
        """Publish the state last written; again for a controller that joined late: the
        same bytes, the same stamps."""
        self.publications.send_state(self._state)

    def _apply_inputs(self) -> None:
        """The inputs of the step about to be taken: the newest command, the push due at its
        time, and the scheduled release."""
        config = self.parameters.config
        before, after = self._total_steps * self._step_ns, (self._total_steps + 1) * self._step_ns
        with self._input_lock:
            command, self._pending_command = self._pending_command, None
        if command is not None:
            self.world.command(command)
            self._stats['commands_applied'] += 1
        push = self._pushes.due(after, seconds_to_nanoseconds(config.human_wrench_timeout))
        self.world.set_external_wrench(*(push or (np.zeros(3), np.zeros(3))))
        release_ns = seconds_to_nanoseconds(config.schedule.release_at)
        if max(before, self._reset_ns) < release_ns <= after:
            self.world.release()

    def _holding_until_reset(self) -> bool:
        """`hold_until_reset`, and no reset yet."""
        return self.parameters.config.hold_until_reset and self._stats['resets'] == 0

    def _held_at(self) -> int | None:
        """The sim time (ns) the sim holds at: by `schedule.hold_at` (after the last reset),
        or until the first reset (`hold_until_reset`, once a controller in fast mode has
        answered the start state); None when it steps on. Read in one lock with the
        schedule, so a reset cannot slip in between."""
        hold_at = seconds_to_nanoseconds(self.parameters.config.schedule.hold_at)
        with self._world_lock:
            now_ns = self._total_steps * self._step_ns
            if self._holding_until_reset():
                held = not self._hold_for_command
            else:
                held = (self._reset_ns < hold_at and not self._hold_for_command
                        and now_ns >= hold_at)
            return now_ns if held else None

    def _announce_held(self, held_ns: int) -> None:
        """Once for each hold: its sim time on /sim/held (latched)."""
        if held_ns != self._announced_hold_ns:  # only the physics thread gets here
            self._announced_hold_ns = held_ns
            self.publications.held.publish(Clock(clock=time_message(held_ns)))

    def _wait_for_push(self) -> None:
        """Fast mode, once a person pushes: every push due by the next step."""
        step_ns = (self._total_steps + 1) * self._step_ns
        timeout = self.parameters.config.lockstep_timeout
        if not self._pushes.wait_until_due(step_ns, timeout, self._stop):
            self._stats['human_lockstep_misses'] += 1
            newest = self._pushes.newest_due_ns()
            self.get_logger().warn(
                f'no push due by {step_ns * 1e-9:.3f} s came within {timeout:g} s (the newest '
                f'is due at {"none" if newest is None else f"{newest * 1e-9:.3f} s"}): '
                'stepping on without the person, whose pushes are not waited for again until '
                'the next one comes', throttle_duration_sec=1.0)

    def _lockstep(self) -> None:
        if self._total_steps % PUBLISHER_CHECK_PERIOD == 1:
            self._controller_present = self.count_publishers(COMMAND_TOPIC) > 0
        if not self._controller_present:
            return
        if not self._commands.wait(self.parameters.config.lockstep_timeout):
            self._stats['lockstep_misses'] += 1
            self.get_logger().warn(
                f'no command for the state of {self._total_steps * self._step_ns * 1e-9:.3f} s '
                f'within {self.parameters.config.lockstep_timeout:g} s: stepping on with the '
                'last one', throttle_duration_sec=1.0)

    def _markers_due(self) -> bool:
        marker_rate_hz = self.parameters.config.marker_rate_hz
        interval = max(1, round(1.0 / (marker_rate_hz * self.world.timestep)))
        return self._total_steps % interval == 0


    # --- latched and periodic ------------------------------------------------------------
    def _publish_latched(self) -> None:
        with self._world_lock:
            truth = self.world.truth.to_dict()
            poses = self.world.pulley_poses()
            reset_ns = self._reset_ns
        self.publications.send_latched(latched_messages(truth, poses, self.world.board.target,
                                    self.world.robot_config.base_frame,
                                    self.get_clock().now().to_msg(), reset_ns))

    def _publish_diagnostics(self) -> None:
        steps = self._total_steps
        real_time_factor = self._real_time_factor.update(steps)
        with self._world_lock:
            tension = self.world.belt.tension() if self.world.belt is not None else 0.0
            holding = self.world.holding
            episode = self.world.time
            fault = self.world.fault
        values = {'time_mode': self.time_mode, 'sim_time_s': f'{steps * self.world.timestep:.3f}',
                  'episode_time_s': f'{episode:.3f}',
                  'real_time_factor': f'{real_time_factor:.2f}',
                  'controller_in_lockstep': str(self._controller_present),
                  'belt_tension_n': f'{tension:.3f}', 'holding_belt': str(holding)}
        self.publications.diagnostics.publish(physics_diagnostics(
            values, self._stats, self._recorder_hold, fault, self.get_clock().now().to_msg()))

    def destroy_node(self) -> None:
        self._stop.set()
        self._commands.wake()
        self._pushes.wake()
        self._recorder_hold.wake()
        self._thread.join(timeout=2.0)
        self.world.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return run_node(SimNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
