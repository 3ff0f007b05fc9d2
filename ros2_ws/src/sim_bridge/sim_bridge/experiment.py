"""Console script `experiment`: the paper's pipeline end to end on the node graph, in simulation.

    experiment [--mode full|quick] [--output-dir DIR] [--config experiment.yaml] [--fresh]

Stages, in order; each leaves its artefacts under the output directory and is recorded
in `run.json` when it completes; a rerun skips completed stages and, inside the episode
stages, completed episodes, so a failed or interrupted run resumes where it stopped:

1. `identify`: the sim's pull test (`pull_test`, the truth seed `seeds.identification`)
   is fitted by `identify`; the planner's config gets the identified Hunt-Crossley model.
2. `offline_paths`: the planner node (started with that config) plans the batch through
   `/planner/generate`.
3. `demonstrations`: offline paths 0..D-1, each on its own randomised task instance,
   followed by `hybrid_controller` while the simulated `operator` corrects them by
   pushing; `recorder` records each episode; the sim releases the belt and evaluates.
4. `train`: the demonstration bags are exported (`demo_recorder.dataset`) and two
   policies trained (`train`): on the human demonstrations only, and on virtual + human.
5. `evaluate`: every held-out instance under four conditions: the offline path alone,
   the offline path corrected by the operator, the policy trained on the human
   demonstrations, the policy trained on virtual + human (served by `policy_server`).
6. `report`: `summary.json` and `report.html` (sim_bridge.experiment_report).

A node that dies, a refused service or a timeout ends the run with one line naming the
stage and the cause; recorded episodes are never deleted (an interrupted episode's bag
stays under `bags/`, and the episode is run again on resume).
"""

from __future__ import annotations

import argparse
import json
import shutil
import signal
import subprocess
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import rclpy
import yaml
from nav_msgs.srv import GetPlan

from bc_policy.demonstrations import read_offline_paths
from belt_description.config import ConfigError
from belt_description.messages import matrix_to_pose, path_message
from belt_description.paths import share_file
from belt_description.process_graph import executable_path
from belt_description.robot import load_robot_config
from belt_description.task_board import load_task_board
from demo_recorder.dataset import export_dataset
from sim_bridge.bringup import Graph, NodeExited
from sim_bridge.experiment_client import ExperimentClient, GraphError
from sim_bridge.experiment_config import (MODES, ExperimentConfig, graph_nodes,
                                          load_config_for_command)
from sim_bridge.experiment_report import CONDITIONS, write_report

STAGES = ('identify', 'offline_paths', 'demonstrations', 'train', 'evaluate', 'report')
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


def run_tool(stage: str, package: str, executable: str, arguments: list[str],
             log_path: Path) -> str:
    """Run a console script of the install tree; its output (StageFailed if it fails)."""
    command = [str(executable_path(package, executable)), *arguments]
    completed = subprocess.run(command, capture_output=True, text=True)
    log_path.parent.mkdir(parents=True, exist_ok=True)
    log_path.write_text(completed.stdout + completed.stderr)
    if completed.returncode != 0:
        last = (completed.stderr.strip() or completed.stdout.strip()).splitlines()[-1:]
        raise StageFailed(stage, f'{executable} exited with code {completed.returncode}: '
                          f'{last[0] if last else "no output"} (log: {log_path})')
    return completed.stdout


class Experiment:

    def __init__(self, config: ExperimentConfig, mode: str, run: Run) -> None:
        self.config, self.mode, self.run = config, mode, run
        self.sizes = config.sizes[mode]
        self.graph = Graph(graph_nodes(config, run.dir), run.dir / 'logs')
        self.client: ExperimentClient | None = None
        self.board = load_task_board()
        self.base_frame = load_robot_config().base_frame
        self.base_T_pulley = self.board.base_T_pulley(self.board.target)
        self._offline_paths = None

    # --- the graph ------------------------------------------------------------------------
    def start_graph(self) -> None:
        planner_config = self.run.artefacts('identify')['planner_config']
        for name in ('sim', 'hybrid_controller', 'operator', 'recorder'):
            self.graph.start(name)
        self.graph.start('planner', config_file=planner_config,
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
        return self.graph.stop_all()

    # --- stages ---------------------------------------------------------------------------
    def identify(self) -> dict:
        directory = self.run.dir / 'identify'
        if directory.exists():
            shutil.rmtree(directory)  # derived data of an unfinished stage: made again
        directory.mkdir(parents=True)
        seed = self.config.seeds.identification
        log(f'identify: pull test on the belt of truth seed {seed}')
        run_tool('identify', 'sim_bridge', 'pull_test',
                 ['--output', str(directory / 'pull_test.csv'), '--bag',
                  str(directory / 'pull_bag'), '--seed', str(seed)],
                 directory / 'pull_test.log')
        fitted_path = directory / 'hunt_crossley.yaml'
        output = run_tool('identify', 'belt_planner', 'identify',
                          [str(directory / 'pull_bag'), '--output', str(fitted_path)],
                          directory / 'identify.log')
        fitted = yaml.safe_load(fitted_path.read_text())['hunt_crossley']
        planner = yaml.safe_load(share_file('config', 'planner.yaml',
                                            package='belt_planner').read_text())
        planner['hunt_crossley'] = fitted
        planner_config = directory / 'planner.yaml'
        planner_config.write_text('# The installed planner.yaml with the Hunt-Crossley model '
                                  'identified from the pull test.\n'
                                  + yaml.safe_dump(planner, sort_keys=False))
        fit = json.loads(output[:output.rindex('}') + 1])
        log(f'identify: k = {fitted["k"]:.1f}, beta = {fitted["beta"]:.3f}, lambda = '
            f'{fitted["lam"]:.1f} from {fit["samples_used"]} samples (R^2 '
            f'{fit["r_squared"]:.4f})')
        return {'planner_config': str(planner_config), 'hunt_crossley': fitted,
                'pull_bag': str(directory / 'pull_bag')}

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
        return {'bag': answer['bag'], 'written': answer['written']}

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
        policy_config = yaml.safe_load(share_file('config', 'policy.yaml',
                                                  package='bc_policy').read_text())
        policy_config['training']['max_epochs'] = self.sizes.max_epochs
        policy_config['training']['seed'] = self.config.seeds.training
        policy_config['virtual']['seed'] = self.config.seeds.training
        config_path = directory / 'policy.yaml'
        config_path.write_text(yaml.safe_dump(policy_config, sort_keys=False))
        offline_bag = self.run.artefacts('offline_paths')['bag']
        artefacts = {'dataset': str(dataset)}
        for name, virtual in POLICIES.items():
            virtual = self.sizes.virtual_demonstrations if virtual is None else virtual
            checkpoint = directory / f'{name}.safetensors'
            report = directory / f'{name}_train.json'
            log(f'train: {name} on {len(bags)} human + {virtual} virtual demonstrations')
            arguments = ['--dataset', str(dataset), '--output', str(checkpoint), '--config',
                         str(config_path), '--virtual-count', str(virtual), '--report',
                         str(report), '--quiet']
            if virtual:
                arguments += ['--offline-bag', offline_bag]
            output = run_tool('train', 'bc_policy', 'train', arguments,
                              directory / f'{name}_train.log')
            best = [line for line in output.splitlines() if line.startswith('best validation')]
            log(f'train: {name}: {best[0] if best else "done"}')
            artefacts[name] = str(checkpoint)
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
            if self.run.done(stage):
                log(f'{stage}: done in an earlier run, skipped')
                continue
            if stage != 'identify' and self.client is None:
                self.start_graph()
            started = time.monotonic()
            try:
                artefacts = getattr(self, stage)()
            except StageFailed:
                self.run.mark(stage, 'failed', time.monotonic() - started)
                raise
            except (NodeExited, GraphError, ConfigError, OSError, ValueError,
                    KeyError) as error:
                self.run.mark(stage, 'failed', time.monotonic() - started, error=str(error))
                raise StageFailed(stage, str(error)) from error
            self.run.mark(stage, 'done', time.monotonic() - started, artefacts=artefacts)
            log(f'{stage}: done in {self.run.record["stages"][stage]["seconds"]:.1f} s')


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
