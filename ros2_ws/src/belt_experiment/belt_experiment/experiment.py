"""Console script `experiment`: the paper's pipeline end to end on the node graph, in simulation.

    experiment [--mode full|quick] [--output-dir DIR] [--config experiment.yaml] [--fresh]

Stages, in order; each leaves its artefacts under the output directory and is recorded
in `run.json` when it completes; a rerun skips completed stages and, inside the episode
stages, completed episodes, so a failed or interrupted run resumes where it stopped:

1. `identify`: the sim's pull test (`sim_bridge.pull_test`, the truth seed
   `seeds.identification`) is fitted (`belt_planner.identify`); the identified Hunt-Crossley
   model becomes a parameter file of the planner.
2. `offline_paths`: the planner node (started with that file after its defaults) plans the
   batch through `/planner/generate`.
3. `demonstrations`: offline paths 0..D-1, each on its own randomised task instance,
   followed by `hybrid_controller` while the simulated `operator` corrects them by
   pushing; `recorder` records each episode; the sim releases the belt and evaluates.
4. `train`: the demonstration bags are exported (`demo_recorder.dataset`) and two
   policies trained (`bc_policy.train`): on the human demonstrations only, and on virtual +
   human.
5. `evaluate`: every held-out instance under four conditions: the offline path alone,
   the offline path corrected by the operator, the policy trained on the human
   demonstrations, the policy trained on virtual + human (served by `policy_server`).
6. `report`: `summary.json` and `report.html` (belt_experiment.report).

A node that dies, a refused service or a timeout ends the run with one line naming the
stage and the cause; recorded episodes are never deleted (an interrupted episode's bag
stays under `bags/`, and the episode is run again on resume).
"""

from __future__ import annotations

import argparse
import json
import shutil
import signal
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable

import rclpy
import yaml
from nav_msgs.srv import GetPlan

from bc_policy.demonstrations import read_offline_paths
from bc_policy.policy_config import load_policy_config
from bc_policy.train import train_policy
from belt_bringup.cell import cell_nodes
from belt_common.messages import matrix_to_pose, path_message
from belt_common.process_graph import Graph, NodeExited
from belt_description.config import ConfigError
from belt_description.robot import load_robot_config
from belt_description.task_board import load_task_board
from belt_experiment.client import ExperimentClient, GraphError
from belt_experiment.config import MODES, ExperimentConfig, load_config_for_command
from belt_experiment.report import CONDITIONS, write_report
from belt_planner.identification import IdentificationError, planner_parameters
from belt_planner.identify import SampleError, identify
from demo_recorder.dataset import export_dataset
from sim_bridge.pull_test import pull_test

RUN_FILE = 'run.json'
POLICIES = {'bc_human': 0, 'bc_virtual': None}  # name -> virtual demonstrations (None: sizes)
RESET_SETTLE = 0.6  # s of sim time after a reset: the controller's 0.5 s wrench tare window


class StageFailed(RuntimeError):
    def __init__(self, stage: str, cause: str) -> None:
        self.stage, self.cause = stage, cause
        super().__init__(f'stage {stage!r} failed: {cause}')


@dataclass(frozen=True)
class EpisodeSpec:
    id: str
    condition: str          # one of experiment_report.CONDITIONS, or 'demonstration'
    seed: int               # the sim's truth seed
    path_index: int         # offline path of the batch (the reference, or the policy's start)
    operator: bool          # the simulated operator corrects while the path is followed

    @property
    def policy(self) -> str | None:
        return self.condition if self.condition in POLICIES else None


def log(message: str) -> None:
    print(f'[experiment] {message}', flush=True)


class Run:
    """One run's output directory and its record of completed stages (`run.json`)."""

    def __init__(self, output_dir: Path, mode: str, fresh: bool) -> None:
        self.dir = output_dir
        if fresh and output_dir.exists():
            shutil.rmtree(output_dir)
        output_dir.mkdir(parents=True, exist_ok=True)
        self.path = output_dir / RUN_FILE
        self.record = (json.loads(self.path.read_text()) if self.path.exists()
                       else {'mode': mode, 'stages': {}})
        if self.record['mode'] != mode:
            raise StageFailed('start', f'{output_dir} holds a {self.record["mode"]!r} run; '
                              f'use --fresh or another --output-dir for mode {mode!r}')

    def done(self, stage: str) -> bool:
        return self.record['stages'].get(stage, {}).get('status') == 'done'

    def artefacts(self, stage: str) -> dict:
        return self.record['stages'][stage]['artefacts']

    def mark(self, stage: str, status: str, seconds: float, **fields) -> None:
        previous = self.record['stages'].get(stage, {})
        self.record['stages'][stage] = {
            'status': status, 'seconds': round(previous.get('seconds', 0.0) + seconds, 2),
            **fields}
        temporary = self.path.with_suffix('.tmp')
        temporary.write_text(json.dumps(self.record, indent=2))
        temporary.replace(self.path)

    def episode_path(self, episode_id: str) -> Path:
        return self.dir / 'episodes' / f'{episode_id}.json'


class Experiment:

    def __init__(self, config: ExperimentConfig, mode: str, run: Run) -> None:
        self.config, self.mode, self.run = config, mode, run
        self.sizes = config.sizes[mode]
        self.graph: Graph | None = None
        self.client: ExperimentClient | None = None
        self.board = load_task_board()
        self.base_frame = load_robot_config().base_frame
        self.base_T_pulley = self.board.base_T_pulley(self.board.target)
        self._offline_paths = None

    # --- the graph ------------------------------------------------------------------------
    def start_graph(self) -> None:
        identified = Path(self.run.artefacts('identify')['planner_parameters'])
        self.graph = Graph(cell_nodes(self.run.dir, self.config.cell_parameters,
                                      extra_files={'planner': [identified]}),
                           self.run.dir / 'logs')
        for name in ('sim', 'hybrid_controller', 'operator', 'recorder'):
            self.graph.start(name)
        self.graph.start('planner',
                         **{'batch.count': self.sizes.offline_paths,
                            'batch.seed': self.config.seeds.offline_paths})
        rclpy.init()
        self.client = ExperimentClient(self.graph.check, self.config.episode.service_timeout)
        log(f'graph up: {list(self.graph.processes)} (pids {self.graph.pids()}); logs in '
            f'{self.graph.log_dir}')
        self.client.sim_now(timeout=self.config.episode.service_timeout)
        self.client.spin_until(lambda: self.client.tool_poses > 0,
                               self.config.episode.service_timeout,
                               'hybrid_controller publishing its tool pose')

    def stop_graph(self) -> dict[str, int]:
        if self.client is not None:
            self.client.destroy_node()
            rclpy.try_shutdown()
            self.client = None
        return self.graph.stop_all() if self.graph is not None else {}

    # --- stages ---------------------------------------------------------------------------
    def identify(self) -> dict:
        directory = self.run.dir / 'identify'
        if directory.exists():
            shutil.rmtree(directory)  # derived data of an unfinished stage: made again
        directory.mkdir(parents=True)
        seed = self.config.seeds.identification
        log(f'identify: pull test on the belt of truth seed {seed}')
        pull = pull_test(seed, directory / 'pull_test.csv', directory / 'pull_bag')
        fit = identify(directory / 'pull_bag')
        parameters = directory / 'planner_parameters.yaml'
        parameters.write_text('# The Hunt-Crossley model identified from the pull test, as '
                              'parameters of node planner.\n'
                              + yaml.safe_dump(planner_parameters(fit), sort_keys=False))
        model = asdict(fit.model)
        log(f'identify: k = {model["k"]:.1f}, beta = {model["beta"]:.3f}, lambda = '
            f'{model["lam"]:.1f} from {fit.samples_used} of {pull.samples} samples (R^2 '
            f'{fit.r_squared:.4f}, RMSE {fit.rmse:.3f} N)')
        return {'planner_parameters': str(parameters), 'hunt_crossley': model,
                'fit': fit.summary(), 'pull_bag': str(directory / 'pull_bag'),
                'true_loop_stiffness_n_per_m': pull.true_loop_stiffness_n_per_m}

    def offline_paths(self) -> dict:
        count = self.sizes.offline_paths
        # From the task's exact start: the nominal world, just reset.
        self.client.set_parameters('sim', {'seed': -1})
        reset = self.client.trigger_json('/sim/reset')
        self.client.wait_sim_time(reset['sim_time_s'] + RESET_SETTLE,
                                  self.config.episode.wall_timeout, 'sim after reset')
        log(f'offline_paths: planning {count} paths (/planner/generate; progress in '
            f'{self.graph.log_dir / "planner.log"})')
        answer = self.client.trigger_json('/planner/generate',
                                          timeout=20 * self.config.episode.service_timeout)
        if answer['written'] < count:
            raise StageFailed('offline_paths', f'only {answer["written"]} of {count} paths '
                              f'planned (failed: {answer["failed"]})')
        log(f'offline_paths: {answer["written"]} paths in {answer["wall_time_s"]} s -> '
            f'{answer["bag"]}')
        # The band the planner kept, as the node has it (its defaults, the cell's file and
        # the identified model's): what the report judges tensions against.
        band = self.client.get_parameters('planner', ['force.lower', 'force.upper'])
        return {'bag': answer['bag'], 'written': answer['written'],
                'force_band_n': [band['force.lower'], band['force.upper']]}

    def demonstrations(self) -> dict:
        seeds = self.config.seeds
        specs = [EpisodeSpec(f'demonstration_{i:02d}', 'demonstration',
                             seeds.demonstrations + i, i, operator=True)
                 for i in range(self.sizes.demonstrations)]
        results = self.episodes('demonstrations', specs)
        return {'episodes': [spec.id for spec in specs],
                'successes': sum(result['success'] for result in results)}

    def train(self) -> dict:
        directory = self.run.dir / 'policies'
        directory.mkdir(exist_ok=True)
        bags = [Path(json.loads(self.run.episode_path(episode).read_text())['bag'])
                for episode in self.run.artefacts('demonstrations')['episodes']]
        dataset = self.run.dir / 'dataset'
        index = export_dataset(bags, dataset)
        if index['skipped']:
            raise StageFailed('train', f'demonstrations not exportable: {index["skipped"]}')
        log(f'train: exported {len(index["episodes"])} demonstrations to {dataset}')
        policy_config = load_policy_config()
        policy_config = policy_config.replace('training', max_epochs=self.sizes.max_epochs,
                                              seed=self.config.seeds.training)
        policy_config = policy_config.replace('virtual', seed=self.config.seeds.training)
        offline_bag = Path(self.run.artefacts('offline_paths')['bag'])
        artefacts = {'dataset': str(dataset)}
        for name, virtual in POLICIES.items():
            virtual = self.sizes.virtual_demonstrations if virtual is None else virtual
            log(f'train: {name} on {len(bags)} human + {virtual} virtual demonstrations')
            outcome = train_policy([dataset], [offline_bag] if virtual else [],
                                   directory / f'{name}.safetensors',
                                   policy_config.replace('virtual', count=virtual))
            (directory / f'{name}_train.json').write_text(json.dumps(outcome.report, indent=2))
            log(f'train: {name}: best validation RMSE {outcome.best_validation_rmse_mm:.2f} mm '
                f'at epoch {outcome.best_epoch} of {outcome.epochs} '
                f'({outcome.train_seconds:.1f} s)')
            artefacts[name] = str(outcome.checkpoint)
        return artefacts

    def evaluate(self) -> dict:
        seeds = self.config.seeds
        instances = range(self.sizes.held_out)
        specs = [EpisodeSpec(f'held_out_{i:02d}_{condition}', condition, seeds.held_out + i,
                             i, operator=condition == 'human')
                 for condition in CONDITIONS for i in instances]
        for policy in (None, *POLICIES):
            group = [spec for spec in specs if spec.policy == policy]
            if policy is not None and not all(self.run.episode_path(s.id).exists()
                                              for s in group):
                self.graph.restart('policy_server',
                                   policy_path=self.run.artefacts('train')[policy])
            self.episodes('evaluate', group)
        return {'episodes': [spec.id for spec in specs]}

    def report(self) -> dict:
        summary = write_report(self.run.dir, self.run.record, self.config, self.mode,
                               self.board)
        log(f'report: {self.run.dir / "summary.json"}, {self.run.dir / "report.html"}')
        return {'summary': str(self.run.dir / 'summary.json'),
                'report': str(self.run.dir / 'report.html'), 'table': summary['table']}

    # --- episodes ---------------------------------------------------------------------------
    def episodes(self, stage: str, specs: list[EpisodeSpec]) -> list[dict]:
        results = []
        for number, spec in enumerate(specs, 1):
            path = self.run.episode_path(spec.id)
            if path.exists():
                results.append(json.loads(path.read_text()))
                continue
            started = time.monotonic()
            result = self.episode(spec)
            result['wall_time_s'] = round(time.monotonic() - started, 2)
            path.parent.mkdir(exist_ok=True)
            path.write_text(json.dumps(result, indent=2))
            results.append(result)
            log(f'{stage} {number}/{len(specs)}: {spec.id} (seed {spec.seed}): '
                f'{"success" if result["success"] else "failure"} '
                f'({result["outcome"]}), peak tension {result["peak_tension_n"]:.1f} N, '
                f'{result["wall_time_s"]:.1f} s')
        return results

    def offline_path(self, index: int):
        if self._offline_paths is None:
            self._offline_paths = read_offline_paths(self.run.artefacts('offline_paths')['bag'])
        return self._offline_paths[index]

    def reference(self, spec: EpisodeSpec):
        """The path the controller follows in this episode, or None with the reason."""
        frame = self.base_frame
        if spec.policy is None:
            path = self.offline_path(spec.path_index)
            return path_message(path.matrices(), path.times, frame, 0), None
        request = GetPlan.Request()
        request.goal.header.frame_id = frame
        request.goal.pose = matrix_to_pose(self.base_T_pulley)
        plan = self.client.call(GetPlan, '/policy_server/generate_path', request).plan
        if not plan.poses:
            return None, 'refused: the policy gave no path (see logs/policy_server.log)'
        return plan, None

    def episode(self, spec: EpisodeSpec) -> dict:
        client, timing = self.client, self.config.episode
        deadline_s = timing.wall_timeout
        client.trigger('/hybrid_controller/stop')
        client.set_parameters('operator', {'enabled': spec.operator})
        client.set_parameters('sim', {'seed': spec.seed})
        client.set_parameters('recorder', {
            'output_dir': str(self.run.dir / 'bags' / spec.id),
            'episode.path_id': f'offline_path_{spec.path_index}',
            'episode.operator': 'simulated' if spec.operator else 'none',
            'episode.seed': spec.seed, 'episode.outcome': '',
            'episode.notes': f'condition {spec.condition}'})
        reset = client.trigger_json('/sim/reset')
        client.wait_sim_time(reset['sim_time_s'] + RESET_SETTLE, deadline_s, 'sim after reset')
        client.trigger('/recorder/start')
        reference, refusal = self.reference(spec)
        outcome, duration = 'released', 0.0
        if reference is not None:
            duration = client.publish_reference(reference)
            start = client.sim_now()
            client.wait_following(timing.service_timeout)
            client.wait_sim_time(start + duration + timing.settle_before_release, deadline_s,
                                 f'episode {spec.id}: following the reference')
        else:
            outcome = refusal
        client.set_bool('/sim/grasp', False)
        client.wait_sim_time(client.sim_now() + timing.settle_after_release, deadline_s,
                             f'episode {spec.id}: settling after release')
        metrics = json.loads(client.trigger('/sim/evaluate', require=False))
        success = bool(metrics['success']) and reference is not None
        client.set_parameters('recorder', {'episode.outcome':
                                           'success' if success else 'failure'})
        recorder = client.trigger('/recorder/stop')
        client.trigger('/hybrid_controller/stop')
        bags = sorted((self.run.dir / 'bags' / spec.id).iterdir())
        return {**asdict(spec), 'success': success, 'outcome': outcome,
                'peak_tension_n': float(metrics.get('peak_tension_n', float('nan'))),
                'reference_duration_s': duration, 'truth': reset['truth'],
                'metrics': metrics, 'bag': str(bags[-1]), 'recorder': recorder}

    # --- the runner -----------------------------------------------------------------------
    def execute(self) -> None:
        for stage in STAGES:
            if self.run.done(stage.name):
                log(f'{stage.name}: done in an earlier run, skipped')
                continue
            if stage.needs_graph and self.client is None:
                self.start_graph()
            started = time.monotonic()
            try:
                artefacts = stage.run(self)
            except StageFailed:
                self.run.mark(stage.name, 'failed', time.monotonic() - started)
                raise
            except (NodeExited, GraphError, ConfigError, IdentificationError, SampleError,
                    OSError, ValueError, RuntimeError, KeyError) as error:
                self.run.mark(stage.name, 'failed', time.monotonic() - started,
                              error=str(error))
                raise StageFailed(stage.name, str(error)) from error
            self.run.mark(stage.name, 'done', time.monotonic() - started, artefacts=artefacts)
            log(f'{stage.name}: done in {self.run.record["stages"][stage.name]["seconds"]:.1f} s')


@dataclass(frozen=True)
class Stage:
    """One stage of the pipeline: its name in run.json, what it does (its artefacts), and
    whether it needs the node graph up."""
    name: str
    run: Callable[[Experiment], dict]
    needs_graph: bool


STAGES: tuple[Stage, ...] = (
    Stage('identify', Experiment.identify, needs_graph=False),
    Stage('offline_paths', Experiment.offline_paths, needs_graph=True),
    Stage('demonstrations', Experiment.demonstrations, needs_graph=True),
    Stage('train', Experiment.train, needs_graph=False),
    Stage('evaluate', Experiment.evaluate, needs_graph=True),
    Stage('report', Experiment.report, needs_graph=False),
)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--mode', choices=MODES, default='full',
                        help='sizes from the config (quick: what CI runs)')
    parser.add_argument('--config', type=Path, help='experiment YAML (default: installed)')
    parser.add_argument('--output-dir', type=Path, help='default: the config\'s output_dir')
    parser.add_argument('--fresh', action='store_true',
                        help='delete the output directory first instead of resuming')
    args = parser.parse_args(argv)
    config = load_config_for_command(args.config)
    output_dir = args.output_dir or config.output_dir
    experiment = None

    def on_signal(signum, frame) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, on_signal)
    started = time.monotonic()
    try:
        run = Run(output_dir, args.mode, args.fresh)
        log(f'mode {args.mode} into {output_dir} ({asdict(config.sizes[args.mode])})')
        experiment = Experiment(config, args.mode, run)
        experiment.execute()
    except StageFailed as error:
        log(f'FAILED: {error}; rerun the same command to resume from this stage')
        return 1
    except KeyboardInterrupt:
        log('interrupted; rerun the same command to resume')
        return 130
    finally:
        if experiment is not None:
            codes = experiment.stop_graph()
            if codes:
                log(f'graph stopped: exit codes {codes}')
    table = run.record['stages']['report']['artefacts']['table']
    log(f'done in {time.monotonic() - started:.0f} s:')
    for row in table:
        log(f'  {row["condition"]:<28} success {row["successes"]}/{row["episodes"]}  '
            f'peak tension {row["peak_tension_mean_n"]:.1f} N (max '
            f'{row["peak_tension_max_n"]:.1f})')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
