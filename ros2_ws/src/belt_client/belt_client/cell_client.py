"""CellClient: one node that drives a running simulated cell, one episode at a time.

It calls the nodes' services (the sim's reset and evaluate, the recorder's start and stop,
the controller's stop, the planner's and the policy server's paths), sets their parameters
through the standard `set_parameters` services, publishes the reference the controller
follows (latched, on `/experiment/reference`) and waits for the sim's hold at an episode's
end (`/sim/held`, latched). It hears the 500 Hz topics (`/clock`, the controller's
correction) only while a wait needs them: a callback for each of their messages would keep
a core of the cell busy for nothing. Given the graph's processes
(belt_common.process_graph.Graph), every wait also watches them, so a node that dies ends
the wait with NodeDied naming it within POLL_PERIOD. The graph's names are
belt_client.graph_names; docs/CLIENT.md has the whole API.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import rclpy
from geometry_msgs.msg import PoseStamped, Vector3Stamped
from nav_msgs.msg import Path as PathMessage
from nav_msgs.srv import GetPlan
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from belt_client import graph_names as names
from belt_client.arguments import NOMINAL_SEED, check_pose, check_seed, check_sim_time
from belt_client.errors import CellError, CellTimeout, NodeDied, PathRefused, ServiceFailed
from belt_client.results import (
    EpisodeMetadata,
    EpisodeResult,
    Evaluation,
    FollowResult,
    RecordingReport,
    ResetResult,
)
from belt_client.timing import RESET_SETTLE, START_DELAY, EpisodeTiming, release_and_hold
from belt_common.lean_node import LeanNode
from belt_common.messages import (
    matrix_to_pose,
    path_message,
    pose_times,
    pose_to_matrix,
    seconds_to_nanoseconds,
    time_to_nanoseconds,
)
from belt_common.process_graph import Graph, NodeExited
from belt_common.qos import LATCHED_QOS, NEWEST_DELIVERED_QOS, STATE_SUBSCRIBER_QOS
from belt_common.service_calls import ServiceCallError, call_service, get_parameters, set_parameters
from belt_description.robot import load_robot_config

# s a wait sleeps when nothing arrives. A message or an answer ends the sleep at once, so
# this only bounds how soon a dead node, a wall deadline or a newly discovered service is
# seen. At 0.02 s the wake-ups of an idle wait took 4 % of a core (0.9 % at 0.1 s): a
# client's share of its cell's CPU, which two cells on two cores pay out of each other's.
POLL_PERIOD = 0.1
POLICY_ANSWER_TIMEOUT = 20.0  # s of wall time for a policy's path (it takes tens of ms)


class _WaitTimedOut(CellTimeout, ServiceCallError):
    """A CellTimeout that belt_common.service_calls takes for its own (it asks again on it)."""


class CellClient(LeanNode):
    """A client of the cell's graph (see the module). `graph`: its processes, watched during
    every wait; without it the client only times out. Initialises rclpy if nobody has; a
    context manager (`close` at the exit)."""

    def __init__(self, graph: Graph | None = None, timing: EpisodeTiming | None = None,
                 node_name: str = 'cell_client') -> None:
        self._owns_rclpy = not rclpy.ok()
        if self._owns_rclpy:
            rclpy.init()
        try:
            super().__init__(node_name)
        except BaseException:
            if self._owns_rclpy:
                rclpy.try_shutdown()
            raise
        self.graph, self.timing = graph, timing or EpisodeTiming()
        self.base_frame = load_robot_config().base_frame
        self.reference_publisher = self.create_publisher(PathMessage, names.REFERENCE_TOPIC,
                                                         LATCHED_QOS)
        self._correction_subscription = None
        self._corrections: list[Vector3Stamped] = []  # since the last reference published
        # One message a reset or an episode, so heard all along (no subscription to discover
        # per episode).
        self._target_pulley: PoseStamped | None = None  # the newest
        self.create_subscription(PoseStamped, names.TARGET_PULLEY_TOPIC,
                                 self._on_target_pulley, LATCHED_QOS)
        self._held_ns: int | None = None  # sim time of the sim's newest hold (/sim/held)
        self.create_subscription(Clock, names.HELD_TOPIC, self._on_held, LATCHED_QOS)
        self._service_clients: dict[str, object] = {}
        self.last_reset: ResetResult | None = None

    def __enter__(self) -> CellClient:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    def close(self) -> None:
        """Destroy the node (and shut rclpy down if this client initialised it)."""
        self.destroy_node()
        if self._owns_rclpy:
            rclpy.try_shutdown()

    def _on_held(self, message: Clock) -> None:
        self._held_ns = time_to_nanoseconds(message.clock)

    def _on_target_pulley(self, message: PoseStamped) -> None:
        self._target_pulley = message

    # --- the episode's steps ---------------------------------------------------------------
    def wait_until_ready(self) -> None:
        """Until the sim holds: a cell started by belt_bringup.cell_graph.start_cell holds at
        0 once the sim and the controller are in lockstep, until the first reset."""
        self.wait_held(0.0, self.timing.service_timeout, 'the sim and the controller in '
                       'lockstep (the sim holding until the first reset)')

    def reset(self, seed: int, wait_tare: bool = False) -> ResetResult:
        """Reset the sim onto the instance of truth `seed` (-1: the nominal world): the arm at
        the task's start holding the belt. `wait_tare`: return once the controller's wrench
        tare (RESET_SETTLE of sim time) is done."""
        seed = check_seed(seed)
        self._set_parameters(names.SIM, {names.SIM_SEED: seed})
        self.last_reset = ResetResult.from_answer(seed, self._trigger_json(names.SIM_RESET))
        if wait_tare:
            self.wait_sim_time(self.last_reset.sim_time_s + RESET_SETTLE, 'sim after reset')
        return self.last_reset

    def reset_nominal(self) -> ResetResult:
        """The task's exact start on the nominal world, the controller's tare done."""
        return self.reset(NOMINAL_SEED, wait_tare=True)

    def measure_pulley(self) -> np.ndarray:
        """base_T_pulley: the target pulley's pose (4x4, base frame) as the cell measures it on
        the instance of the last reset (the sim's `/sim/target_pulley`, stamped with it)."""
        reset = self._require_reset('measure_pulley')
        # Within a microsecond: the reset's time comes as float seconds; an earlier reset's
        # is at least a sim step (2 ms) before.
        after_ns = seconds_to_nanoseconds(reset.sim_time_s) - 1000
        self.spin_until(lambda: self._target_pulley is not None and time_to_nanoseconds(
            self._target_pulley.header.stamp) >= after_ns, self.timing.service_timeout,
            f'{names.TARGET_PULLEY_TOPIC} after the reset at {reset.sim_time_s:.3f} s',
            names.SIM)
        return pose_to_matrix(self._target_pulley.pose)

    def plan(self, goal: np.ndarray, start: np.ndarray | None = None) -> PathMessage:
        """The planner's path (`/planner/plan`) to the target pulley at `goal` (base_T_pulley),
        from `start` (the gripper's pose; None: the robot's configuration now), its poses
        stamped from 0 s; PathRefused if it has none."""
        return self._get_plan(names.PLANNER_PLAN, goal, start, self.timing.service_timeout, 1)

    def policy_path(self, goal: np.ndarray, start: np.ndarray | None = None) -> PathMessage:
        """The served policy's path (`/policy_server/generate_path`), as `plan`. Asked up to
        three times when unanswered: the server has often just been (re)started."""
        return self._get_plan(names.POLICY_GENERATE_PATH, goal, start, POLICY_ANSWER_TIMEOUT, 3)

    def wait_for_policy_server(self, timeout: float) -> None:
        """Until `/policy_server/generate_path` is up (a policy_server just started)."""
        client = self._service_client(GetPlan, names.POLICY_GENERATE_PATH)
        self.spin_until(client.service_is_ready, timeout,
                        f'service {names.POLICY_GENERATE_PATH} to come up', names.POLICY_SERVER)

    def follow(self, path: PathMessage, start_s: float | None = None,
               recording: Recording | None = None) -> FollowResult:
        """Have the controller follow `path` (poses stamped at their times) from sim time
        `start_s` (None: START_DELAY from now); the sim lets go of the belt
        `settle_before_release` after its end and holds `settle_after_release` later, when
        this returns. `recording`, if not started yet, starts once the reference and the
        release are set, before the reference starts (its bag then holds the whole
        episode)."""
        if not path.poses:
            raise ValueError('follow: the path has no poses')
        start_s = self.sim_time_s() + START_DELAY if start_s is None else \
            check_sim_time(start_s, 'follow: start_s')
        return self._follow(path, start_s, recording, 'the reference followed')

    def evaluate(self) -> Evaluation:
        """The sim's judgement of the belt as it is now (`/sim/evaluate`)."""
        return Evaluation.from_metrics(self._trigger_json(names.SIM_EVALUATE, require=False))

    def record(self, bag_dir: Path, metadata: EpisodeMetadata) -> Recording:
        """The recorder set to write the next episode into `bag_dir` with `metadata` (at once);
        the Recording starts and stops it (a context manager: from the entry to the exit)."""
        self._set_parameters(names.RECORDER, {
            names.RECORDER_OUTPUT_DIR: str(bag_dir), names.RECORDER_PATH_ID: metadata.path_id,
            names.RECORDER_OPERATOR: metadata.operator, names.RECORDER_SEED: metadata.seed,
            names.RECORDER_OUTCOME: '', names.RECORDER_NOTES: metadata.notes})
        return Recording(self)

    def stop_controller(self) -> None:
        """The controller stops following (it holds the arm where it is)."""
        self._trigger(names.CONTROLLER_STOP)

    def enable_operator(self, enabled: bool) -> None:
        """Whether the simulated operator corrects the followed path by pushing."""
        self._set_parameters(names.OPERATOR, {names.OPERATOR_ENABLED: bool(enabled)})

    def run_episode(self, seed: int, path: PathMessage | None, bag_dir: Path,
                    metadata: EpisodeMetadata, operator: bool) -> EpisodeResult:
        """One recorded episode, all on sim time from its reset (so the same whatever the
        client's latency): the controller stopped, the operator on or off, the recorder set,
        the sim reset onto `seed`; `path` (None: none, the arm holds still) published to start
        START_DELAY after the reset, the release and the hold scheduled after it, the recorder
        started; once the sim holds, its evaluation, the outcome into the bag, the recorder
        and the controller stopped."""
        self.stop_controller()
        self.enable_operator(operator)
        recording = self.record(bag_dir, metadata)
        reset = self.reset(seed)
        start_s = reset.sim_time_s + START_DELAY
        following = self._follow(path, start_s, recording, f'episode {bag_dir.name}: the '
                                 'reference followed' if path is not None else
                                 f'episode {bag_dir.name} (no reference)')
        evaluation = self.evaluate()
        success = evaluation.success and path is not None
        recording.set_outcome('success' if success else 'failure')
        report = recording.stop()
        self.stop_controller()
        return EpisodeResult(reset, following, evaluation, report, path is not None)

    # --- the planner's batch ---------------------------------------------------------------
    def generate_paths(self, timeout: float) -> dict:
        """The planner's batch of offline paths (`/planner/generate`): its JSON summary (bag,
        requested, written, failed, wall_time_s)."""
        return self._trigger_json(names.PLANNER_GENERATE, timeout=timeout)

    def planner_force_band(self) -> tuple[float, float]:
        """The planner's force band (N) as the node has it."""
        with self._service_errors(names.PLANNER):
            values = get_parameters(self, names.PLANNER, [names.PLANNER_FORCE_LOWER,
                                                          names.PLANNER_FORCE_UPPER],
                                    **self._call_options(names.PLANNER))
        return values[names.PLANNER_FORCE_LOWER], values[names.PLANNER_FORCE_UPPER]

    # --- sim time --------------------------------------------------------------------------
    def sim_time_s(self) -> float:
        """The sim's time now (its next /clock). The sim must be stepping (after a reset)."""
        return self._hear_clock(lambda ns: True, self.timing.service_timeout,
                                f'{names.CLOCK_TOPIC} (the sim stepping)') * 1e-9

    def wait_sim_time(self, sim_time: float, what: str) -> None:
        """Until /clock reaches `sim_time` (s), compared in ns as the sim counts its steps
        (belt_common.messages.seconds_to_nanoseconds says why). Not for the end of an
        episode, where the sim stops publishing /clock: wait_held."""
        target_ns = seconds_to_nanoseconds(sim_time)
        self._hear_clock(lambda ns: ns >= target_ns, self.timing.wall_timeout, what)

    def wait_held(self, hold_at: float, timeout: float, what: str) -> None:
        """Until the sim holds (by its schedule, or at its start until the first reset) at
        `hold_at` (s) or later (`/sim/held`)."""
        target_ns = seconds_to_nanoseconds(hold_at)
        self.spin_until(lambda: self._held_ns is not None and self._held_ns >= target_ns,
                        timeout, what, names.SIM)

    def spin_until(self, done: Callable[[], bool], timeout: float, what: str,
                   node: str | None = None) -> None:
        """Spin until `done()`; CellTimeout after `timeout` wall seconds (pointing to `node`'s
        log); NodeDied within POLL_PERIOD of a node's death."""
        deadline = time.monotonic() + timeout
        while not done():
            self.check_graph()
            if time.monotonic() > deadline:
                raise _WaitTimedOut(f'{what}: nothing after {timeout:.0f} s',
                                    *self._log_of(node))
            rclpy.spin_once(self, timeout_sec=POLL_PERIOD)

    def check_graph(self) -> None:
        """NodeDied if a node of the graph has stopped running."""
        if self.graph is not None:
            try:
                self.graph.check()
            except NodeExited as error:
                raise NodeDied(str(error)) from None

    # --- the parts ----------------------------------------------------------------------------
    def _require_reset(self, what: str) -> ResetResult:
        if self.last_reset is None:
            raise CellError(f'{what}: no reset yet (CellClient.reset first: it makes the '
                            'instance)')
        return self.last_reset

    def _follow(self, path: PathMessage | None, start_s: float, recording: Recording | None,
                what: str) -> FollowResult:
        duration = self._publish_reference(path, start_s) if path is not None else 0.0
        release_at, hold_at = release_and_hold(start_s, duration, self.timing)
        self._set_parameters(names.SIM, {names.SIM_RELEASE_AT: release_at,
                                         names.SIM_HOLD_AT: hold_at})
        if recording is not None and not recording.started:  # (a `with` has started it)
            recording.start()
        if path is not None:
            self._wait_following()  # from START_DELAY after the reset
        self.wait_held(hold_at, self.timing.wall_timeout,
                       f'{what}: the sim holding at {hold_at:.3f} s (released, settled)')
        return FollowResult(start_s, duration, release_at, hold_at)

    def _publish_reference(self, path: PathMessage, start_s: float) -> float:
        """Publish `path` stamped to start at `start_s` for the controller; its duration (s)."""
        # The controller publishes its correction only while it follows a reference: heard
        # from before it can start, until _wait_following has one.
        if self._correction_subscription is not None:
            self.destroy_subscription(self._correction_subscription)
        self._corrections = []
        self._correction_subscription = self.create_subscription(
            Vector3Stamped, names.CORRECTION_TOPIC, self._corrections.append,
            STATE_SUBSCRIBER_QOS)
        message = restamped(path, start_s)
        self.reference_publisher.publish(message)
        return float(pose_times(message)[-1])

    def _wait_following(self) -> None:
        """Until the controller follows the reference just published (its correction)."""
        timeout = self.timing.wall_timeout
        try:
            self.spin_until(lambda: bool(self._corrections), timeout,
                            'waiting for the controller')
        except CellTimeout:
            raise CellTimeout(f'{names.CONTROLLER} did not follow the reference within '
                              f'{timeout:.0f} s (no {names.CORRECTION_TOPIC})',
                              *self._log_of(names.CONTROLLER)) from None
        finally:
            self.destroy_subscription(self._correction_subscription)
            self._correction_subscription = None

    def _hear_clock(self, done: Callable[[int], bool], timeout: float, what: str) -> int:
        """The newest /clock (ns) once `done` of it, heard only for this wait."""
        newest: list[int] = []
        subscription = self.create_subscription(
            Clock, names.CLOCK_TOPIC,
            lambda message: newest.append(time_to_nanoseconds(message.clock)),
            NEWEST_DELIVERED_QOS)
        try:
            self.spin_until(lambda: bool(newest) and done(newest[-1]), timeout, what, names.SIM)
        finally:
            self.destroy_subscription(subscription)
        return newest[-1]

    def _get_plan(self, service: str, goal: np.ndarray, start: np.ndarray | None,
                  timeout: float, attempts: int) -> PathMessage:
        goal = check_pose(goal, f'{service}: goal')
        request = GetPlan.Request()
        request.goal.header.frame_id = self.base_frame
        request.goal.pose = matrix_to_pose(goal)
        if start is not None:  # an empty start frame: the robot's configuration now
            request.start.header.frame_id = self.base_frame
            request.start.pose = matrix_to_pose(check_pose(start, f'{service}: start'))
        plan = self._call(GetPlan, service, request, timeout, attempts).plan
        if not plan.poses:
            raise PathRefused(f'{service} answered no path for the goal at '
                              f'{np.round(goal[:3, 3], 4).tolist()} m',
                              *self._log_of(names.node_of(service)))
        return path_message(np.array([pose_to_matrix(p.pose) for p in plan.poses]),
                            pose_times(plan), self.base_frame, 0)

    def _log_of(self, node: str | None) -> tuple[str | None, Path | None]:
        """(node, its log file if the graph knows it) for an error's pointer."""
        process = self.graph.processes.get(node) if self.graph is not None and node else None
        return node, process.log_path if process is not None else None

    def _service_client(self, service_type, name: str):
        if name not in self._service_clients:
            self._service_clients[name] = self.create_client(service_type, name)
        return self._service_clients[name]

    def _call_options(self, node: str, timeout: float | None = None) -> dict:
        return {'timeout': self.timing.service_timeout if timeout is None else timeout,
                'spin_until': lambda done, wait, what: self.spin_until(done, wait, what, node),
                'clients': self._service_clients}

    @contextmanager
    def _service_errors(self, node: str) -> Iterator[None]:
        """A failed call to `node` (belt_common.service_calls) as ServiceFailed."""
        try:
            yield
        except CellError:
            raise
        except ServiceCallError as error:
            raise ServiceFailed(str(error), *self._log_of(node)) from None

    def _call(self, service_type, name: str, request, timeout: float | None = None,
              attempts: int = 1):
        node = names.node_of(name)
        with self._service_errors(node):
            return call_service(self, service_type, name, request, attempts=attempts,
                                **self._call_options(node, timeout))

    def _trigger(self, name: str, timeout: float | None = None, require: bool = True) -> str:
        """Call a std_srvs/Trigger; its message (ServiceFailed if it answers failure and
        `require`)."""
        response = self._call(Trigger, name, Trigger.Request(), timeout)
        if require and not response.success:
            raise ServiceFailed(f'{name}: {response.message}', *self._log_of(names.node_of(name)))
        return response.message

    def _trigger_json(self, name: str, timeout: float | None = None,
                      require: bool = True) -> dict:
        message = self._trigger(name, timeout, require)
        try:
            return json.loads(message)
        except json.JSONDecodeError:
            raise ServiceFailed(f'{name} answered no JSON: {message!r}',
                                *self._log_of(names.node_of(name))) from None

    def _set_parameters(self, node: str, values: dict[str, object]) -> None:
        with self._service_errors(node):
            results = set_parameters(self, node, values, **self._call_options(node))
        for (name, value), result in zip(values.items(), results):
            if not result.successful:
                raise ServiceFailed(f'{node}: parameter {name} = {value!r} refused: '
                                    f'{result.reason}', *self._log_of(node))


class Recording:
    """The recorder's next episode, set up by CellClient.record: `start`, `set_outcome`,
    `stop` (the report). As a context manager it starts at the entry (unless started) and
    stops at the exit; an exit by an error stops it too if the graph still answers."""

    def __init__(self, client: CellClient) -> None:
        self.client = client
        self.started = self.stopped = False
        self.report: RecordingReport | None = None

    def start(self) -> None:
        if self.started:
            raise CellError('the recording has already been started')
        self.client._trigger(names.RECORDER_START)
        self.started = True

    def set_outcome(self, outcome: str) -> None:
        """The episode's outcome in its bag's metadata (`episode.outcome`)."""
        self.client._set_parameters(names.RECORDER, {names.RECORDER_OUTCOME: outcome})

    def stop(self) -> RecordingReport:
        if not self.started or self.stopped:
            raise CellError('stop: the recording is not running')
        self.stopped = True
        self.report = RecordingReport.from_answer(
            self.client._trigger_json(names.RECORDER_STOP))
        return self.report

    def __enter__(self) -> Recording:
        if not self.started:
            self.start()
        return self

    def __exit__(self, error_type, error, traceback) -> None:
        if self.stopped:
            return
        if error_type is None:
            self.stop()
            return
        try:  # the error is what the caller needs to see; the bag is closed if possible
            self.stop()
        except CellError:
            pass


def restamped(path: PathMessage, start_s: float) -> PathMessage:
    """The path with its header stamped `start_s` (when to start following it) and its poses
    at start_s + their time."""
    start_ns = seconds_to_nanoseconds(start_s)
    return path_message(np.array([pose_to_matrix(p.pose) for p in path.poses]),
                        pose_times(path), path.header.frame_id, start_ns)
