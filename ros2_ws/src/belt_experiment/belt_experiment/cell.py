"""A cell: one copy of the simulated cell's node graph with the client that drives it, and
the experiment's episodes on it.

The graph is belt_bringup's (`sim`, `hybrid_controller`, `simulated_operator`, `recorder`,
`policy_server`, and `planner` in the cell that plans the offline paths, with the
identified belt model as its parameter file), started by belt_bringup.cell_graph.start_cell;
logs go to `<log_dir>/<node>.log`. An episode is belt_client's `CellClient.run_episode` (its
steps all on sim time from the reset) on a reference: an offline path, or the policy
server's path for the target pulley (the nominal one, or with `goal: measured` the
instance's as the cell measures it after a reset of its own). Its record (a dict, saved as
JSON by the caller) holds its spec, outcome, metrics, truth, bag and the correction's size
as the bag recorded it; an episode whose bag is incomplete is run again.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from pathlib import Path

from nav_msgs.msg import Path as PathMessage

from bc_policy.demonstrations import read_offline_paths
from belt_bringup.cell_graph import cell_nodes, start_cell
from belt_client.cell_client import CellClient
from belt_client.errors import PathRefused
from belt_client.results import EpisodeMetadata, EpisodeResult
from belt_client.timing import EpisodeTiming
from belt_common.messages import path_message
from belt_common.process_graph import Graph
from belt_experiment.results import (
    CORRECTION_TOPIC,
    correction_size,
    correction_while_following,
    failure_reason,
    read_episode_bag,
    recorded_from_the_start,
)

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
        self.client: CellClient | None = None
        self.serving: str | None = None  # the policy checkpoint policy_server was started with
        self._offline_paths: dict[Path, list] = {}

    def start(self, planner: bool = False) -> None:
        """Start the graph (belt_bringup.cell_graph.start_cell: the planner only for the
        offline paths' cell, as an episode never calls it) and its client, once the sim and
        the controller are in lockstep."""
        try:
            start_cell(self.graph, planner, self.planner_overrides)
            self.client = CellClient(self.graph, self.timing, node_name='experiment')
            self.client.wait_until_ready()
        except BaseException:
            # A cell that did not come up leaves no node behind: one left running on the
            # domain answered the next run's calls beside that run's own (two recorders
            # wrote each episode).
            self.stop()
            raise

    def stop(self) -> dict[str, int]:
        """Stop the client and the graph; the nodes' exit codes."""
        if self.client is not None:
            self.client.close()
            self.client = None
        return self.graph.stop_all()

    def serve(self, checkpoint: str | None) -> None:
        """Have policy_server serve `checkpoint` (restarted with it when it serves another)."""
        if checkpoint is not None and checkpoint != self.serving:
            self.graph.restart('policy_server', policy_path=checkpoint)
            # torch's import alone took over 20 s with two cells starting at once.
            self.client.wait_for_policy_server(POLICY_SERVER_START_TIMEOUT)
            self.serving = checkpoint

    def _offline_path(self, bag: Path, index: int):
        if bag not in self._offline_paths:
            self._offline_paths[bag] = read_offline_paths(bag)
        return self._offline_paths[bag][index]

    def _reference(self, spec: EpisodeSpec, offline_bag: Path, base_T_pulley,
                   base_T_start, base_frame: str) -> PathMessage | None:
        """The path the controller follows in this episode (pose stamps from 0 s), or None
        if the policy gave none."""
        if spec.policy is None:
            path = self._offline_path(offline_bag, spec.path_index)
            return path_message(path.matrices(), path.times, base_frame, 0)
        if spec.goal == 'measured':  # the instance's pulley, as the cell measures it
            self.client.reset(spec.seed)
            base_T_pulley = self.client.measure_pulley()
        try:
            return self.client.policy_path(base_T_pulley, start=base_T_start)
        except PathRefused:
            return None

    def episode(self, spec: EpisodeSpec, offline_bag: Path, base_T_pulley, base_T_start,
                base_frame: str) -> dict:
        """Run the episode until its bag is complete (at most MAX_ATTEMPTS times; an
        incomplete bag is kept, its report in the record's `incomplete`)."""
        started = time.monotonic()
        self.serve(spec.policy)  # before the episode: a restart takes seconds
        reference = self._reference(spec, offline_bag, base_T_pulley, base_T_start,
                                    base_frame)
        incomplete = []
        for _ in range(MAX_ATTEMPTS):
            record = self._attempt(spec, reference)
            if record['recorder']['complete']:
                break
            incomplete.append(record['recorder'])
        record['incomplete'] = incomplete
        record['wall_time_s'] = round(time.monotonic() - started, 2)
        return record

    def _attempt(self, spec: EpisodeSpec, reference: PathMessage | None) -> dict:
        result = self.client.run_episode(
            spec.seed, reference, self.run_dir / 'bags' / spec.id,
            EpisodeMetadata(path_id=f'offline_path_{spec.path_index}',
                            operator='simulated' if spec.operator else 'none', seed=spec.seed,
                            notes=f'condition {spec.condition}'),
            operator=spec.operator)
        return episode_record(spec, result)


def episode_record(spec: EpisodeSpec, result: EpisodeResult) -> dict:
    """The episode's record: its spec, outcome, figures, and the correction its bag holds
    while the reference was followed (all the cell reads of the bag)."""
    following, metrics = result.following, result.evaluation.metrics
    outcome = 'released' if result.followed_path else REFUSED
    report = result.recording.report
    traces = read_episode_bag(result.recording.bag, (CORRECTION_TOPIC,))
    if result.followed_path and not recorded_from_the_start(traces, following.start_s):
        # Incomplete all the same: recorded again (results.recorded_from_the_start).
        report = {**report, 'complete': False, 'began_after_the_start': True}
    return {**asdict(spec), 'success': result.success, 'outcome': outcome,
            'failure_reason': '' if result.success else failure_reason(outcome, metrics),
            'peak_tension_n': result.evaluation.peak_tension_n,
            'reference_duration_s': following.duration_s, 'truth': result.reset.truth,
            'metrics': metrics, 'bag': str(result.recording.bag), 'recorder': report,
            **correction_size(correction_while_following(traces, following.start_s,
                                                         following.release_at_s))}
