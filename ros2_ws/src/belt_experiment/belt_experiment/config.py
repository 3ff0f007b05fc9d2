"""The experiment's configuration (`config/experiment.yaml`), validated (pure: no rclpy).

The experiment's sizes, seeds and episode timing, and which parameter file the cell's nodes
run with (belt_bringup's `cell.yaml` unless it names another).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

from bc_policy.policy_config import PULLEYS
from belt_client.timing import EpisodeTiming
from belt_description.config import ConfigError, ConfigReader, load_yaml
from belt_description.paths import share_file

MODES = ('full', 'quick')
@dataclass(frozen=True)
class Sizes:
    offline_paths: int
    demonstrations: int
    virtual_demonstrations: int
    held_out: int
    max_epochs: int


@dataclass(frozen=True)
class Seeds:
    identification: int
    demonstrations: int
    held_out: int
    offline_paths: int
    training: int


TRAINING_DEMONSTRATIONS = ('successful', 'all')


@dataclass(frozen=True)
class ExperimentConfig:
    path: Path
    output_dir: Path
    seeds: Seeds
    sizes: dict[str, Sizes]
    episode: EpisodeTiming
    cell_parameters: Path | None  # the cell's parameter file; None: belt_bringup's cell.yaml
    training_demonstrations: str  # which demonstrations the policies learn from
    training_pulley: str          # bc_policy data.pulley, and so the served paths' goal


def default_config_path() -> Path:
    return share_file('config', 'experiment.yaml', package='belt_experiment')


def _read_sizes(reader: ConfigReader) -> Sizes:
    sizes = Sizes(offline_paths=reader.integer('offline_paths', minimum=1, maximum=10000),
                  demonstrations=reader.integer('demonstrations', minimum=2, maximum=1000),
                  virtual_demonstrations=reader.integer('virtual_demonstrations', minimum=0,
                                                        maximum=100000),
                  held_out=reader.integer('held_out', minimum=1, maximum=1000),
                  max_epochs=reader.integer('max_epochs', minimum=1, maximum=100000))
    reader.finish()
    if sizes.demonstrations > sizes.offline_paths:
        raise reader.error('demonstrations', f'{sizes.demonstrations} demonstrations need as '
                           f'many offline paths, got {sizes.offline_paths}')
    if sizes.held_out > sizes.offline_paths:
        raise reader.error('held_out', f'{sizes.held_out} held-out instances run as many '
                           f'offline paths, got {sizes.offline_paths}')
    return sizes


def load_experiment_config(path: Path | str | None = None) -> ExperimentConfig:
    """Read and check the experiment file (default: the installed experiment.yaml)."""
    path = Path(path) if path is not None else default_config_path()
    reader = load_yaml(path)
    seeds_reader = reader.section('seeds')
    # The identified belt may be the nominal one (-1, the sim's convention).
    seeds = Seeds(**{name: seeds_reader.integer(name, minimum=-1 if name == 'identification'
                                                else 0, maximum=2 ** 31 - 1)
                     for name in Seeds.__dataclass_fields__})
    seeds_reader.finish()
    sizes_reader = reader.section('sizes')
    sizes = {mode: _read_sizes(sizes_reader.section(mode)) for mode in MODES}
    sizes_reader.finish()
    episode_reader = reader.section('episode')
    episode = EpisodeTiming(
        settle_before_release=episode_reader.number('settle_before_release', minimum=0.0,
                                                    maximum=60.0),
        settle_after_release=episode_reader.number('settle_after_release', minimum=0.1,
                                                   maximum=60.0),
        wall_timeout=episode_reader.number('wall_timeout', minimum=1.0, maximum=3600.0),
        service_timeout=episode_reader.number('service_timeout', minimum=1.0, maximum=3600.0))
    episode_reader.finish()
    cell = reader.raw('cell_parameters')
    if cell not in ('', None) and not isinstance(cell, str):
        raise reader.error('cell_parameters', f'must be a file name or empty, got {cell!r}')
    cell_parameters = (path.parent / cell) if cell else None
    if cell_parameters is not None and not cell_parameters.is_file():
        raise reader.error('cell_parameters', f'{cell_parameters}: no such file')
    training_reader = reader.section('training')
    training_demonstrations = training_reader.string('demonstrations',
                                                     choices=TRAINING_DEMONSTRATIONS)
    training_pulley = training_reader.string('pulley', choices=PULLEYS)
    training_reader.finish()
    config = ExperimentConfig(path=path, output_dir=Path(reader.string('output_dir')),
                              seeds=seeds, sizes=sizes, episode=episode,
                              cell_parameters=cell_parameters,
                              training_demonstrations=training_demonstrations,
                              training_pulley=training_pulley)
    reader.finish()
    return config


def load_config_for_command(path: Path | None) -> ExperimentConfig:
    """`load_experiment_config` for a console script: a bad file is one line on stderr
    and exit code 2."""
    try:
        return load_experiment_config(path)
    except ConfigError as error:
        print(f'error: {error}', file=sys.stderr)
        raise SystemExit(2) from None
