"""Console script `experiment`: the paper's pipeline end to end on the node graph, in simulation.

    experiment [--mode full|quick] [--output-dir DIR] [--config experiment.yaml] [--fresh]
               [--held-out-seed FIRST] [--held-out COUNT] [--from-run DIR]

Stages, in order; each leaves its artefacts under the output directory and is recorded
in `run.json` when it completes; a rerun skips completed stages and, inside the episode
stages, completed episodes, so a failed or interrupted run resumes where it stopped:

1. `identify`: the sim's pull test (`sim_bridge.pull_experiment`, the truth seed
   `seeds.identification`) is fitted (`belt_planner.identify`); the identified Hunt-Crossley
   model becomes a parameter file of the planner.
2. `offline_paths`: the planner node (started with that file after its defaults) plans the
   batch through `/planner/generate`.
3. `demonstrations`: offline paths 0..D-1, each on its own randomised task instance,
   followed by `hybrid_controller` while the `simulated_operator` corrects them by
   pushing; `recorder` records each episode; the sim releases the belt and evaluates.
4. `train`: the demonstrations that succeeded (`training.demonstrations`) are exported
   (`demo_recorder.dataset`) and three policies trained (`bc_policy.train`): on them alone,
   on virtual + them, and on virtual + them with the paper's state only; their states
   relative to each demonstration's measured target pulley (`training.pulley`).
5. `evaluate`: every held-out instance (truth seeds `--held-out-seed` .. + `--held-out`,
   by default the config's) under five conditions: the offline path alone, the offline path
   corrected by the operator, and the paths of the three policies (served by
   `policy_server`, the goal each instance's measured target pulley).
6. `report`: `summary.json` and `report.html` (belt_experiment.report).

`--from-run DIR` takes stages 1-4 from the run in DIR (its policies, its demonstrations) and
evaluates them on this run's held-out instances: a second seed range without training again.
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
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import yaml

from bc_policy.demonstrations import read_offline_paths
from bc_policy.policy_config import load_policy_config
from bc_policy.train import train_policy
from belt_client.errors import CellError
from belt_common.kinematics import Kinematics
from belt_description.config import ConfigError
from belt_description.robot import load_robot_config
from belt_description.task_board import load_task_board
from belt_experiment.cell import Cell, EpisodeSpec
from belt_experiment.cell_pool import (
    CellSettings,
    LocalCells,
    RayCells,
    default_cell_count,
    describe_failures,
)
from belt_experiment.config import MODES, ExperimentConfig, load_config_for_command
from belt_experiment.report import write_report
from belt_experiment.results import CONDITIONS
from belt_experiment.run import RUN_FILE, HeldOut, Run, StageFailed, log
from belt_planner.identification import IdentificationError, planner_parameters
from belt_planner.identify import SampleError, identify
from demo_recorder.dataset import export_dataset
from sim_bridge.pull_experiment import pull_experiment


@dataclass(frozen=True)
class PolicySpec:
    state: str       # what the policy sees (bc_policy model.state)
    virtual: bool    # trained on virtual demonstrations too


POLICIES = {'bc_human': PolicySpec('position_and_progress', virtual=False),
            'bc_virtual': PolicySpec('position_and_progress', virtual=True),
            'bc_virtual_position': PolicySpec('position', virtual=True)}


@dataclass(frozen=True)
class Cells:
    """Where the episodes run: `count` cells, local worker processes or, with `ray` (an
    address, 'auto' or 'local'), Ray actors (`shared`: the run's directory is on a
    filesystem every node of the cluster mounts)."""
    count: int
    ray: str | None = None
    shared: bool = False


class Experiment:

    def __init__(self, config: ExperimentConfig, mode: str, run: Run, held_out: HeldOut,
                 cells: Cells) -> None:
        self.config, self.mode, self.run, self.held_out = config, mode, run, held_out
        self.cells = cells
        self.sizes = config.sizes[mode]
        self.cell: Cell | None = None  # the planner's, while the offline paths are planned
        self.board = load_task_board()
        self.base_frame = load_robot_config().base_frame
        self.base_T_pulley = self.board.base_T_pulley(self.board.target)
        kinematics = Kinematics()
        self.base_T_start = kinematics.frame_pose(kinematics.config.home)

    # --- the graph ------------------------------------------------------------------------
    def cell_settings(self) -> CellSettings:
        offline = self.run.record['stages'].get('offline_paths', {})
        return CellSettings(
            run_dir=self.run.dir,
            planner_parameters=Path(self.run.artefacts('identify')['planner_parameters']),
            cell_parameters=self.config.cell_parameters, timing=self.config.episode,
            # From home, the task's start: from the robot's configuration at the call, the
            # paths differed by micrometres run to run, and so did every episode after them.
            planner_overrides={'batch.count': self.sizes.offline_paths,
                               'batch.seed': self.config.seeds.offline_paths,
                               'batch.start': 'home'},
            offline_bag=Path(offline.get('artefacts', {}).get('bag', '')),
            base_T_pulley=self.base_T_pulley, base_T_start=self.base_T_start,
            base_frame=self.base_frame)

    def stop_cell(self) -> dict[str, int]:
        codes, self.cell = (self.cell.stop() if self.cell is not None else {}), None
        return codes

    # --- stages ---------------------------------------------------------------------------
    def identify(self) -> dict:
        directory = self.run.dir / 'identify'
        if directory.exists():
            shutil.rmtree(directory)  # derived data of an unfinished stage: made again
        directory.mkdir(parents=True)
        seed = self.config.seeds.identification
        log(f'identify: pull test on the belt of truth seed {seed}')
        pull = pull_experiment(seed, directory / 'pull_experiment.csv', directory / 'pull_bag')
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
        """Planned on a cell of this process (the episodes' cells come after)."""
        self.cell = self.cell_settings().make_cell(0)
        self.cell.start(planner=True)
        graph = self.cell.graph
        log(f'graph up: {list(graph.processes)} (pids {graph.pids()}); logs in '
            f'{graph.log_dir}')
        try:
            return self._plan_offline_paths()
        finally:
            codes = self.stop_cell()
            if any(codes.values()):
                log(f'offline_paths: graph stopped with exit codes {codes}')

    def _plan_offline_paths(self) -> dict:
        count = self.sizes.offline_paths
        client = self.cell.client
        client.reset_nominal()  # from the task's exact start
        log(f'offline_paths: planning {count} paths (/planner/generate; progress in '
            f'{self.cell.graph.log_dir / "planner.log"})')
        answer = client.generate_paths(timeout=20 * self.config.episode.service_timeout)
        if answer['written'] < count:
            raise StageFailed('offline_paths', f'only {answer["written"]} of {count} paths '
                              f'planned (failed: {answer["failed"]})')
        log(f'offline_paths: {answer["written"]} paths in {answer["wall_time_s"]} s -> '
            f'{answer["bag"]}')
        # The band the planner kept, as the node has it (its defaults, the cell's file and
        # the identified model's): what the report judges tensions against.
        return {'bag': answer['bag'], 'written': answer['written'],
                'force_band_n': list(client.planner_force_band())}

    def demonstrations(self) -> dict:
        seeds = self.config.seeds
        specs = [EpisodeSpec(f'demonstration_{i:02d}', 'demonstration',
                             seeds.demonstrations + i, i, operator=True)
                 for i in range(self.sizes.demonstrations)]
        results = self.episodes('demonstrations', specs)
        return {'episodes': [spec.id for spec in specs],
                'successes': sum(result['success'] for result in results)}

    def _training_demonstrations(self) -> tuple[list[str], str, str]:
        """(episode ids, the selection made, a note on it) of the demonstrations to learn
        from."""
        episodes = self.run.artefacts('demonstrations')['episodes']
        successful = [e for e in episodes if self.run.episode(e)['success']]
        if self.config.training_demonstrations == 'all':
            return episodes, 'all', f'{len(successful)} of the {len(episodes)} succeeded'
        if len(successful) >= 2:
            return successful, 'successful', (f'{len(successful)} of the {len(episodes)} '
                                              'succeeded')
        note = (f'only {len(successful)} of the {len(episodes)} demonstrations succeeded; '
                'a validation split needs 2, so the policies learn from all of them')
        log(f'train: {note}')
        return episodes, 'all', note

    def train(self) -> dict:
        directory = self.run.dir / 'policies'
        directory.mkdir(exist_ok=True)
        chosen, selection, note = self._training_demonstrations()
        bags = [Path(self.run.episode(episode)['bag']) for episode in chosen]
        dataset = self.run.dir / 'dataset'
        if dataset.exists():
            shutil.rmtree(dataset)  # derived data of an unfinished stage: made again
        index = export_dataset(bags, dataset)
        if index['skipped']:
            raise StageFailed('train', f'demonstrations not exportable: {index["skipped"]}')
        # A demonstration's name in the dataset is its bag's; its episode is the bag's folder.
        episode_of = {Path(entry['file']).stem: Path(entry['bag']).parent.name
                      for entry in index['episodes']}
        log(f'train: {len(chosen)} demonstrations ({selection}) exported to {dataset}')
        policy_config = load_policy_config()
        policy_config = policy_config.replace('training', max_epochs=self.sizes.max_epochs,
                                              seed=self.config.seeds.training)
        # Virtual demonstrations: the batch's other offline paths (not the demonstrations'
        # own references), fitted, plus the demonstrations' pure corrections.
        others = read_offline_paths(self.run.artefacts('offline_paths')['bag'])[
            self.sizes.demonstrations:]
        artefacts = {'dataset': str(dataset), 'selection': selection, 'note': note,
                     'policies': {}}
        for name, spec in POLICIES.items():
            virtual = self.sizes.virtual_demonstrations if spec.virtual else 0
            log(f'train: {name} ({spec.state}) on {len(chosen)} human + {virtual} virtual '
                'demonstrations')
            config = policy_config.replace('virtual', count=virtual,
                                           seed=self.config.seeds.training)
            config = config.replace('model', state=spec.state).replace(
                'data', pulley=self.config.training_pulley)
            outcome = train_policy([dataset], others if virtual else [],
                                   directory / f'{name}.safetensors', config)
            (directory / f'{name}_train.json').write_text(json.dumps(outcome.report, indent=2))
            log(f'train: {name}: validation RMSE {outcome.validation_rmse_mm:.2f} mm, '
                f'network kept at epoch {outcome.kept_epoch} of {outcome.epochs} '
                f'({outcome.train_seconds:.1f} s)')
            artefacts['policies'][name] = {
                'checkpoint': str(outcome.checkpoint), 'state': spec.state,
                'pulley': self.config.training_pulley,
                'human_demonstrations': len(chosen), 'virtual_demonstrations': outcome.virtual,
                'trained_on': [episode_of[n] for n in outcome.trained_on],
                'validated_on': [episode_of[n] for n in outcome.validated_on],
                'validation_rmse_mm': outcome.validation_rmse_mm}
        return artefacts

    def held_out_ids(self) -> dict[str, list[str]]:
        return {condition: [self.held_out.episode_id(seed, condition)
                            for seed in self.held_out.seeds] for condition in CONDITIONS}

    def evaluate(self) -> dict:
        policies = self.run.artefacts('train')['policies']
        specs = [EpisodeSpec(self.held_out.episode_id(seed, condition), condition, seed,
                             index, operator=condition == 'human',
                             policy=policies[condition]['checkpoint']
                             if condition in policies else None,
                             # A run from before the measured pulley: its policies' nominal.
                             goal=policies.get(condition, {}).get('pulley', 'nominal'))
                 for condition in CONDITIONS
                 for index, seed in enumerate(self.held_out.seeds)]
        self.episodes('evaluate', specs)
        return {'episodes': [spec.id for spec in specs], 'held_out_seeds': self.held_out.seeds}

    def report(self) -> dict:
        demonstrations = self.run.artefacts('demonstrations')['episodes']
        held_out = self.held_out_ids()
        wanted = demonstrations + [i for ids in held_out.values() for i in ids]
        episodes = {i: self.run.episode(i) for i in wanted if self.run.episode_path(i).exists()}
        seeds = {'demonstrations': self.config.seeds.demonstrations,
                 'held_out': self.held_out.seeds}
        summary = write_report(self.run.dir, self.run.record, self.sizes, seeds, episodes,
                               held_out, demonstrations,
                               self.run.artefacts('train')['policies'], self.board)
        log(f'report: {self.run.dir / "summary.json"}, {self.run.dir / "report.html"}')
        return {'summary': str(self.run.dir / 'summary.json'),
                'report': str(self.run.dir / 'report.html'), 'table': summary['table']}

    # --- episodes ---------------------------------------------------------------------------
    def episodes(self, stage: str, specs: list[EpisodeSpec]) -> list[dict]:
        """Run the episodes of `specs` that have no record yet on the run's cells (to
        whichever cell is free, in cells.dispatch_order: a policy's episodes run together);
        every episode's record, in the order of `specs`."""
        todo = [spec for spec in specs if not self.run.episode_path(spec.id).exists()]
        if todo:
            count = min(self.cells.count, len(todo))
            settings = self.cell_settings()
            pool = (RayCells(settings, count, self.cells.ray, self.cells.shared)
                    if self.cells.ray else LocalCells(settings, count))
            where = f'Ray at {self.cells.ray}' if self.cells.ray else 'this machine'
            log(f'{stage}: {len(todo)} episodes on {count} cell{"s" * (count > 1)} '
                f'({where}); {len(specs) - len(todo)} done earlier')
            failures: list[tuple[int, str, str]] = []
            finished = [len(specs) - len(todo)]

            def on_message(message: tuple) -> None:
                kind, cell = message[0], message[1]
                if kind == 'up':
                    log(f'cell {cell}: {message[2]}')
                elif kind == 'failed':
                    failures.append((cell, message[2], message[3]))
                    log(f'cell {cell}: FAILED{" " + message[2] if message[2] else ""}: '
                        f'{message[3]}')
                elif kind == 'episode':
                    finished[0] += 1
                    self._save_episode(stage, cell, message[2], finished[0], len(specs))
            pool.run(todo, on_message)
            if failures:
                raise StageFailed(stage, describe_failures(failures))
        return [self.run.episode(spec.id) for spec in specs]

    def _save_episode(self, stage: str, cell: int, record: dict, number: int,
                      total: int) -> None:
        record['cell'] = cell
        path = self.run.episode_path(record['id'])
        path.parent.mkdir(exist_ok=True)
        temporary = path.with_suffix('.tmp')
        temporary.write_text(json.dumps(record, indent=2))
        temporary.replace(path)
        log(f'{stage} {number}/{total}: {record["id"]} (seed {record["seed"]}, cell {cell}): '
            f'{"success" if record["success"] else "failure"}'
            f'{"" if record["success"] else " (" + record["failure_reason"] + ")"}, '
            f'peak tension {record["peak_tension_n"]:.1f} N, correction '
            f'{record["correction_rms_mm"]:.1f} mm RMS, {record["wall_time_s"]:.1f} s')

    # --- the runner -----------------------------------------------------------------------
    def execute(self) -> None:
        for stage in STAGES:
            if self.run.done(stage.name):
                log(f'{stage.name}: done in an earlier run, skipped')
                continue
            started = time.monotonic()
            try:
                artefacts = stage.run(self)
            except StageFailed:
                self.run.mark(stage.name, 'failed', time.monotonic() - started)
                raise
            except (CellError, ConfigError, IdentificationError,
                    SampleError, OSError, ValueError, RuntimeError, KeyError) as error:
                self.run.mark(stage.name, 'failed', time.monotonic() - started,
                              error=str(error))
                raise StageFailed(stage.name, str(error)) from error
            self.run.mark(stage.name, 'done', time.monotonic() - started, artefacts=artefacts)
            log(f'{stage.name}: done in {self.run.record["stages"][stage.name]["seconds"]:.1f} s')


@dataclass(frozen=True)
class Stage:
    """One stage of the pipeline: its name in run.json and what it does (its artefacts)."""
    name: str
    run: Callable[[Experiment], dict]


STAGES: tuple[Stage, ...] = (
    Stage('identify', Experiment.identify),
    Stage('offline_paths', Experiment.offline_paths),
    Stage('demonstrations', Experiment.demonstrations),
    Stage('train', Experiment.train),
    Stage('evaluate', Experiment.evaluate),
    Stage('report', Experiment.report),
)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--mode', choices=MODES, default='full',
                        help='sizes from the config (quick: what CI runs)')
    parser.add_argument('--config', type=Path, help='experiment YAML (default: installed)')
    parser.add_argument('--output-dir', type=Path, help='default: the config\'s output_dir')
    parser.add_argument('--fresh', action='store_true',
                        help='delete the output directory first instead of resuming')
    parser.add_argument('--held-out-seed', type=int, help='truth seed of the first unseen '
                        'instance (default: the config\'s seeds.held_out)')
    parser.add_argument('--held-out', type=int, help='how many unseen instances (default: '
                        'the mode\'s sizes.held_out)')
    parser.add_argument('--from-run', type=Path, help='take identification, offline paths, '
                        'demonstrations and policies from this run\'s output directory')
    parser.add_argument('--cells', type=int, default=default_cell_count(),
                        help='episodes at once, each on a cell of its own (default: one per '
                        'core this process may use, here %(default)s)')
    parser.add_argument('--ray', metavar='ADDRESS', help='run the cells as actors of the Ray '
                        "cluster at ADDRESS ('auto': the one this machine belongs to, 'local': "
                        'start one here); without it no Ray process is started')
    parser.add_argument('--ray-shared', action='store_true', help='the output directory is on '
                        'a filesystem every Ray node mounts (else bags are copied back)')
    args = parser.parse_args(argv)
    if args.cells < 1:
        parser.error('--cells must be at least 1')
    config = load_config_for_command(args.config)
    output_dir = args.output_dir or config.output_dir
    sizes = config.sizes[args.mode]
    held_out = HeldOut(config.seeds.held_out if args.held_out_seed is None
                       else args.held_out_seed,
                       sizes.held_out if args.held_out is None else args.held_out)
    if held_out.first_seed < 0 or not 1 <= held_out.count <= sizes.offline_paths:
        parser.error(f'--held-out-seed must be >= 0 and --held-out 1..{sizes.offline_paths} '
                     '(each instance runs one offline path of the batch)')
    if args.from_run is not None and not (args.from_run / RUN_FILE).is_file():
        parser.error(f'--from-run {args.from_run}: no {RUN_FILE} there')
    experiment = None

    def on_signal(signum, frame) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, on_signal)
    started = time.monotonic()
    try:
        run = Run(output_dir, args.mode, args.fresh, held_out)
        if args.from_run is not None:
            run.take_training_from(args.from_run)
        log(f'mode {args.mode} into {output_dir} ({asdict(sizes)}); held-out truth seeds '
            f'{held_out.seeds[0]}-{held_out.seeds[-1]}')
        experiment = Experiment(config, args.mode, run, held_out,
                                Cells(args.cells, args.ray, args.ray_shared))
        experiment.execute()
    except StageFailed as error:
        log(f'FAILED: {error}; rerun the same command to resume from this stage')
        return 1
    except KeyboardInterrupt:
        log('interrupted; rerun the same command to resume')
        return 130
    finally:
        if experiment is not None:
            codes = experiment.stop_cell()
            if codes:
                log(f'graph stopped: exit codes {codes}')
    table = run.record['stages']['report']['artefacts']['table']
    log(f'done in {time.monotonic() - started:.0f} s:')
    for row in table:
        low, high = row['success_rate_ci95']
        log(f'  {row["condition"]:<58} {row["successes"]:>2}/{row["episodes"]:<2} '
            f'(95 % {100 * low:.0f}-{100 * high:.0f} %)  peak tension '
            f'{row["peak_tension_mean_n"]:.1f} N (max {row["peak_tension_max_n"]:.1f})')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
