"""The experiment's configuration (`config/experiment.yaml`), validated (pure: no rclpy).

One file holds the node graph (which executables run, with which parameters) and the
experiment's sizes, seeds and episode timing; `bringup`, the launch file and `experiment`
all read it through `load_experiment_config`.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from belt_description.config import ConfigError, ConfigReader, load_yaml
from belt_description.paths import share_file

MODES = ('full', 'quick')
# The graph the experiment needs, each node with the package its executable lives in.
GRAPH_NODES = {'sim': 'sim_bridge', 'hybrid_controller': 'hybrid_controller',
               'operator': 'hybrid_controller', 'recorder': 'demo_recorder',
               'planner': 'belt_planner', 'policy_server': 'bc_policy'}


@dataclass(frozen=True)
class NodeSpec:
    """One process of the graph: `ros2 run <package> <executable>` with parameters."""
    executable: str
    package: str
    parameters: dict[str, Any]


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


@dataclass(frozen=True)
class EpisodeTiming:
    settle_before_release: float
    settle_after_release: float
    wall_timeout: float
    service_timeout: float


@dataclass(frozen=True)
class ExperimentConfig:
    path: Path
    output_dir: Path
    seeds: Seeds
    sizes: dict[str, Sizes]
    episode: EpisodeTiming
    graph: dict[str, NodeSpec]


def default_config_path() -> Path:
    return share_file('config', 'experiment.yaml', package='sim_bridge')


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


def _read_graph(reader: ConfigReader) -> dict[str, NodeSpec]:
    graph = {}
    for executable, package in GRAPH_NODES.items():
        node = reader.section(executable)
        declared = node.string('package')
        if declared != package:
            raise node.error('package', f'{executable} is in package {package!r}, '
                             f'not {declared!r}')
        parameters = node.raw('parameters')
        if not isinstance(parameters, dict) or not all(isinstance(k, str) for k in parameters):
            raise node.error('parameters', 'must map parameter names to values')
        node.finish()
        graph[executable] = NodeSpec(executable, package, dict(parameters))
    reader.finish()
    return graph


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
    config = ExperimentConfig(path=path, output_dir=Path(reader.string('output_dir')),
                              seeds=seeds, sizes=sizes, episode=episode,
                              graph=_read_graph(reader.section('graph')))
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


def graph_nodes(config: ExperimentConfig, output_dir: Path,
                policy_path: Path | None = None) -> list[NodeSpec]:
    """The graph's processes for a run writing into `output_dir`: the configured
    parameters plus the run's paths. `bringup`, the launch file and `experiment` all start
    the graph from this list, so they cannot drift apart."""
    run_parameters = {
        'recorder': {'output_dir': str(output_dir / 'bags')},
        'planner': {'batch.output_dir': str(output_dir / 'offline_paths')},
        'policy_server': {'policy_path': str(policy_path) if policy_path else ''},
    }
    return [NodeSpec(spec.executable, spec.package,
                     {**spec.parameters, **run_parameters.get(spec.executable, {})})
            for spec in config.graph.values()]
