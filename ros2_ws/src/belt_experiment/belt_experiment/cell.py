"""A cell: one copy of the simulated cell's node graph with the client that drives it, and
the episodes it runs.

The graph is belt_bringup's (`sim`, `hybrid_controller`, `simulated_operator`, `recorder`,
`policy_server`, and `planner` in the cell that plans the offline paths, with the
identified belt model as its parameter file); logs go to `<log_dir>/<node>.log`. An
episode, all through the graph: `/hybrid_controller/stop`; the simulated_operator's `enabled`; the
sim's `seed`; the recorder's `output_dir` and `episode.*` metadata; `/sim/reset` (the arm
back at the start, the belt looped on the large pulley and held); 0.6 s of sim time for
the controller's wrench tare; `/recorder/start`; the reference (an offline path, or the
policy server's path for the target pulley: the nominal one, or with `goal: measured` the
instance's as `/sim/target_pulley` reports it after a reset of its own) published latched on
`/experiment/reference`, stamped to start START_DELAY after the reset; the sim's release
scheduled at its end plus `settle_before_release`, and its hold `settle_after_release`
later (all on sim time, so an episode is the same whatever the client's latency);
`/sim/evaluate` once the sim says it holds (`/sim/held`); `episode.outcome`;
`/recorder/stop`. The episode's record (a dict, saved as JSON by the caller) holds its spec,
outcome, metrics, truth, bag and the correction's size.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import rclpy
from nav_msgs.msg import Path as PathMessage
from nav_msgs.srv import GetPlan

from bc_policy.demonstrations import read_offline_paths
from belt_bringup.cell_graph import cell_nodes
from belt_common.messages import (
    matrix_to_pose,
    path_message,
    pose_times,
    pose_to_matrix,
    seconds_to_nanoseconds,
)
from belt_common.process_graph import Graph
from belt_experiment.client import ExperimentClient
from belt_experiment.config import EpisodeTiming
from belt_experiment.results import (
    CORRECTION_TOPIC,
    correction_size,
    correction_while_following,
    failure_reason,
    read_episode_bag,
    recorded_from_the_start,
)

RESET_SETTLE = 0.6  # s of sim time after a reset: the controller's 0.5 s wrench tare window
# s of sim time from a reset to the reference's start: the tare window and the client's
# latency in publishing it (sim time runs while it does).
START_DELAY = 2.0
POLICY_ANSWER_TIMEOUT = 20.0  # s of wall time for a path (it takes tens of ms)
POLICY_SERVER_START_TIMEOUT = 120.0  # s of wall time for a (re)started policy_server
MAX_ATTEMPTS = 3  # an episode whose bag is incomplete is recorded again, at most so often
REFUSED = 'refused: the policy gave no path (see logs/policy_server.log)'


@dataclass(frozen=True)
class EpisodeSpec:
    id: str
    condition: str          # one of results.CONDITIONS, or 'demonstration'
    seed: int               # the sim's truth seed
    path_index: int         # offline path of the batch (the reference, or the policy's start)
    operator: bool          # the simulated operator corrects while the path is followed
    policy: str | None = None  # the checkpoint the policy server serves the reference from
    goal: str = 'nominal'   # the policy's goal: the 'nominal' target pulley or the 'measured'


class Cell:
    """The graph of one cell and its client; `start`, episodes, `stop`."""

    def __init__(self, run_dir: Path, log_dir: Path, planner_parameters: Path,
                 cell_parameters: Path | None, timing: EpisodeTiming,
                 planner_overrides: dict[str, object]) -> None:
        self.run_dir, self.timing = run_dir, timing
        self.graph = Graph(cell_nodes(run_dir, cell_parameters,
                                      extra_files={'planner': [planner_parameters]}), log_dir)
        self.planner_overrides = planner_overrides
        self.client: ExperimentClient | None = None
        self.serving: str | None = None  # the policy checkpoint policy_server was started with
        self._offline_paths: dict[Path, list] = {}

    def start(self, planner: bool = False) -> None:
        """Start the graph; the planner only when asked for (the offline paths' cell): an
        episode never calls it, and idle it still took a third of a core, hearing every
        /clock and /joint_states at 500 Hz.

        The sim takes no step before the first reset (`hold_until_reset`): every episode
        begins with one, and the lockstep had run for 1-3 s of wall time before it, while
        the other cells' nodes were still starting on the same cores. It holds once the
        controller has answered its start state, so its hold says both are up and in
        lockstep.
        """
        try:
            self.graph.start('sim', hold_until_reset=True)
            for name in ('hybrid_controller', 'simulated_operator', 'recorder'):
                self.graph.start(name)
            if planner:
                self.graph.start('planner', **self.planner_overrides)
            rclpy.init()
            self.client = ExperimentClient(self.graph.check, self.timing.service_timeout)
            self.client.wait_held(0.0, self.timing.service_timeout,
                                  'the sim and the controller in lockstep (the sim holding '
                                  'until the first reset)')
        except BaseException:
            # A cell that did not come up leaves no node behind: one left running on the
            # domain answered the next run's calls beside that run's own (two recorders
            # wrote each episode).
            self.stop()
            rclpy.try_shutdown()  # also when the client was never made
            raise

    def stop(self) -> dict[str, int]:
        """Stop the client and the graph; the nodes' exit codes."""
        if self.client is not None:
            self.client.destroy_node()
            rclpy.try_shutdown()
            self.client = None
        return self.graph.stop_all()

    def serve(self, checkpoint: str | None) -> None:
        """Have policy_server serve `checkpoint` (restarted with it when it serves another)."""
        if checkpoint is not None and checkpoint != self.serving:
            self.graph.restart('policy_server', policy_path=checkpoint)
            # torch's import alone took over 20 s with two cells starting at once.
            self.client.wait_service(GetPlan, '/policy_server/generate_path',
                                     POLICY_SERVER_START_TIMEOUT)
            self.serving = checkpoint

    def reset_nominal(self) -> None:
        """The task's exact start on the nominal world, the controller's tare done."""
        self.client.set_parameters('sim', {'seed': -1})
        reset = self.client.trigger_json('/sim/reset')
        self.client.wait_sim_time(reset['sim_time_s'] + RESET_SETTLE, self.timing.wall_timeout,
                                  'sim after reset')

    def _offline_path(self, bag: Path, index: int):
        if bag not in self._offline_paths:
            self._offline_paths[bag] = read_offline_paths(bag)
        return self._offline_paths[bag][index]

    def measure_pulley(self, seed: int) -> np.ndarray:
        """The target pulley's pose (base frame) on the instance of truth `seed`, as the
        cell measures it: the sim reset onto that instance, then its `/sim/target_pulley`."""
        self.client.set_parameters('sim', {'seed': seed})
        reset = self.client.trigger_json('/sim/reset')
        return self.client.measured_pulley(reset['sim_time_s'], self.timing.service_timeout)

    def _reference(self, spec: EpisodeSpec, offline_bag: Path, base_T_pulley,
                   base_T_start, base_frame: str):
        """The path the controller follows in this episode (pose stamps from 0 s), or None
        with the reason."""
        if spec.policy is None:
            path = self._offline_path(offline_bag, spec.path_index)
            return path_message(path.matrices(), path.times, base_frame, 0), None
        if spec.goal == 'measured':
            base_T_pulley = self.measure_pulley(spec.seed)
        request = GetPlan.Request()
        request.start.header.frame_id = request.goal.header.frame_id = base_frame
        request.start.pose = matrix_to_pose(base_T_start)  # where every episode starts
        request.goal.pose = matrix_to_pose(base_T_pulley)
        # Asked again when unanswered: the server has often just been restarted (serve).
        plan = self.client.call(GetPlan, '/policy_server/generate_path', request,
                                timeout=POLICY_ANSWER_TIMEOUT, attempts=3).plan
        if not plan.poses:
            return None, REFUSED
        return path_message(np.array([pose_to_matrix(p.pose) for p in plan.poses]),
                            pose_times(plan), base_frame, 0), None

    def episode(self, spec: EpisodeSpec, offline_bag: Path, base_T_pulley, base_T_start,
                base_frame: str) -> dict:
        """Run the episode until its bag is complete (at most MAX_ATTEMPTS times; an
        incomplete bag is kept, its report in the record's `incomplete`)."""
        started = time.monotonic()
        self.serve(spec.policy)  # before the episode: a restart takes seconds
        reference, refusal = self._reference(spec, offline_bag, base_T_pulley, base_T_start,
                                             base_frame)
        incomplete = []
        for _ in range(MAX_ATTEMPTS):
            record = self._attempt(spec, reference, refusal)
            if record['recorder']['complete']:
                break
            incomplete.append(record['recorder'])
        record['incomplete'] = incomplete
        record['wall_time_s'] = round(time.monotonic() - started, 2)
        return record

    def _attempt(self, spec: EpisodeSpec, reference, refusal: str | None) -> dict:
        client, timing = self.client, self.timing
        bag_dir = self.run_dir / 'bags' / spec.id
        client.trigger('/hybrid_controller/stop')
        client.set_parameters('simulated_operator', {'enabled': spec.operator})
        client.set_parameters('sim', {'seed': spec.seed})
        client.set_parameters('recorder', {
            'output_dir': str(bag_dir), 'episode.path_id': f'offline_path_{spec.path_index}',
            'episode.operator': 'simulated' if spec.operator else 'none',
            'episode.seed': spec.seed, 'episode.outcome': '',
            'episode.notes': f'condition {spec.condition}'})
        reset = client.trigger_json('/sim/reset')
        # Everything of the episode on sim time from the reset on, whatever the client's
        # latency: the reference starts at its stamp, START_DELAY after the reset.
        start = reset['sim_time_s'] + START_DELAY
        outcome, duration = 'released', 0.0
        if reference is not None:
            duration = client.publish_reference(restamped(reference, start))
        else:
            outcome = refusal
        release_at = start + _milliseconds(duration + timing.settle_before_release)
        hold_at = release_at + _milliseconds(timing.settle_after_release)
        client.set_parameters('sim', {'schedule.release_at': release_at,
                                      'schedule.hold_at': hold_at})
        client.trigger('/recorder/start')
        if reference is not None:
            client.wait_following(timing.wall_timeout)  # from START_DELAY after the reset
        client.wait_held(hold_at, timing.wall_timeout,
                         f'episode {spec.id}: the sim holding at {hold_at:.3f} s (the reference '
                         'followed, released, settled)')
        metrics = json.loads(client.trigger('/sim/evaluate', require=False))
        success = bool(metrics['success']) and reference is not None
        client.set_parameters('recorder', {'episode.outcome':
                                           'success' if success else 'failure'})
        report = json.loads(client.trigger('/recorder/stop'))
        client.trigger('/hybrid_controller/stop')
        bag = Path(report['bag'])
        traces = read_episode_bag(bag, (CORRECTION_TOPIC,))  # all the cell reads of it
        if reference is not None and not recorded_from_the_start(traces, start):
            # Incomplete all the same: recorded again (results.recorded_from_the_start).
            report = {**report, 'complete': False, 'began_after_the_start': True}
        return {**asdict(spec), 'success': success, 'outcome': outcome,
                'failure_reason': '' if success else failure_reason(outcome, metrics),
                'peak_tension_n': float(metrics.get('peak_tension_n', float('nan'))),
                'reference_duration_s': duration, 'truth': reset['truth'],
                'metrics': metrics, 'bag': str(bag), 'recorder': report,
                **correction_size(correction_while_following(traces, start, release_at))}


def _milliseconds(seconds: float) -> float:
    """`seconds` rounded up to a whole ms: episode times that come out the same numbers
    whatever sim time the episode starts at."""
    return math.ceil(round(seconds * 1000.0, 6)) / 1000.0


def restamped(path: PathMessage, start_s: float) -> PathMessage:
    """The path with its header stamped `start_s` (when to start following it) and its poses
    at start_s + their time."""
    start_ns = seconds_to_nanoseconds(start_s)
    return path_message(np.array([pose_to_matrix(p.pose) for p in path.poses]),
                        pose_times(path), path.header.frame_id, start_ns)
