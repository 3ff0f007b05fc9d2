"""The behaviour-cloning configuration (config/policy.yaml) as validated dataclasses.

The same reader checks the YAML file and the copy of it stored in every checkpoint, so a
checkpoint can only hold a configuration the file format allows.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bc_policy.virtual import FitSettings
from belt_description.config import ConfigReader, load_yaml
from belt_description.paths import share_file

# The pulley a demonstration's states are relative to. `measured`: the target pulley as
# measured in the cell while it was recorded (the dataset's `target_pulley_position`; the
# nominal one for a demonstration without it), and a served path's goal is then the
# measured pulley of its instance; `nominal`: the task board's modelled pulley for every
# demonstration (docs/BC_POLICY.md, "Which pulley").
PULLEYS = ('measured', 'nominal')


@dataclass(frozen=True)
class DataSettings:
    step_length: float
    still_radius: float
    end_repeats: int
    pulley: str = 'measured'  # one of PULLEYS


@dataclass(frozen=True)
class VirtualSettings:
    count: int
    seed: int
    fit: FitSettings


# What the policy sees. `position`: the paper's state, the tool position relative to the
# target pulley. `position_and_progress`: that and the progress, the steps taken along the
# path so far times the step length: the path's phase (docs/BC_POLICY.md, "State").
STATES = ('position', 'position_and_progress')
# Which network training keeps: the one at the end of the learning-rate schedule, or the one
# with the lowest validation rollout RMSE (early stopping).
KEEP = ('final', 'best_validation')


@dataclass(frozen=True)
class ModelSettings:
    hidden_layers: tuple[int, ...]
    state: str = 'position_and_progress'

    @property
    def state_size(self) -> int:
        return 3 if self.state == 'position' else 4


@dataclass(frozen=True)
class TrainingSettings:
    seed: int
    validation_fraction: float
    max_epochs: int
    batch_size: int
    learning_rate: float
    state_noise: float
    progress_noise: float
    evaluate_every: int
    keep: str      # one of KEEP: which network training returns (training.py)
    patience: int  # of `keep: best_validation`
    threads: int


@dataclass(frozen=True)
class RolloutSettings:
    max_steps: int
    stop_step_fraction: float
    stop_progress_fraction: float
    smoothing_window: int
    max_tool_speed: float
    sample_period: float
    joint_velocity_scale: float
    state_margin: float


@dataclass(frozen=True)
class PolicyConfig:
    data: DataSettings
    virtual: VirtualSettings
    model: ModelSettings
    training: TrainingSettings
    rollout: RolloutSettings

    def to_dict(self) -> dict[str, Any]:
        """The YAML layout (virtual.fit flattened into virtual), for checkpoints."""
        values = dataclasses.asdict(self)
        values['virtual'].update(values['virtual'].pop('fit'))
        values['model']['hidden_layers'] = list(values['model']['hidden_layers'])
        return values

    def replace(self, section: str, **changes) -> PolicyConfig:
        return dataclasses.replace(self, **{section: dataclasses.replace(
            getattr(self, section), **changes)})


def default_config_path() -> Path:
    return share_file('config', 'policy.yaml', package='bc_policy')


def load_policy_config(path: Path | str | None = None) -> PolicyConfig:
    path = path or default_config_path()
    return read_policy_config(load_yaml(path))


def policy_config_from_dict(values: Mapping[str, Any], origin: str) -> PolicyConfig:
    return read_policy_config(ConfigReader(origin, values))


def read_policy_config(reader: ConfigReader) -> PolicyConfig:
    section = reader.section('data')
    data = DataSettings(step_length=section.number('step_length', positive=True, maximum=0.05),
                        still_radius=section.number('still_radius', minimum=0.0, maximum=0.05),
                        end_repeats=section.integer('end_repeats', minimum=1, maximum=100),
                        pulley=section.string('pulley', choices=PULLEYS))
    section.finish()

    section = reader.section('virtual')
    virtual = VirtualSettings(
        count=section.integer('count', minimum=0, maximum=100_000),
        seed=section.integer('seed', minimum=0),
        fit=FitSettings(
            max_degree=section.integer('max_degree', minimum=1, maximum=60),
            holdout_every=section.integer('holdout_every', minimum=2, maximum=100),
            relative_tolerance=section.number('relative_tolerance', minimum=0.0, maximum=10.0),
            absolute_tolerance=section.number('absolute_tolerance', minimum=0.0,
                                              maximum=0.01)))
    section.finish()

    section = reader.section('model')
    layers = section.raw('hidden_layers')
    if (not isinstance(layers, (list, tuple)) or not layers
            or not all(isinstance(w, int) and not isinstance(w, bool) and 1 <= w <= 4096
                       for w in layers)):
        raise section.error('hidden_layers', f'must be a non-empty list of layer widths '
                            f'(integers 1-4096), got {layers!r}')
    model = ModelSettings(tuple(layers), section.string('state', choices=STATES))
    section.finish()

    section = reader.section('training')
    training = TrainingSettings(
        seed=section.integer('seed', minimum=0),
        validation_fraction=section.number('validation_fraction', positive=True, maximum=0.9),
        max_epochs=section.integer('max_epochs', minimum=1, maximum=100_000),
        batch_size=section.integer('batch_size', minimum=1, maximum=1_000_000),
        learning_rate=section.number('learning_rate', positive=True, maximum=1.0),
        state_noise=section.number('state_noise', minimum=0.0, maximum=0.05),
        progress_noise=section.number('progress_noise', minimum=0.0, maximum=0.5),
        evaluate_every=section.integer('evaluate_every', minimum=1, maximum=10_000),
        keep=section.string('keep', choices=KEEP),
        patience=section.integer('patience', minimum=1, maximum=10_000),
        threads=section.integer('threads', minimum=1, maximum=64))
    section.finish()

    section = reader.section('rollout')
    rollout = RolloutSettings(
        max_steps=section.integer('max_steps', minimum=2, maximum=100_000),
        stop_step_fraction=section.number('stop_step_fraction', positive=True, maximum=1.0),
        stop_progress_fraction=section.number('stop_progress_fraction', minimum=0.0,
                                              maximum=1.0),
        smoothing_window=section.integer('smoothing_window', minimum=1, maximum=101),
        max_tool_speed=section.number('max_tool_speed', positive=True, maximum=1.0),
        sample_period=section.number('sample_period', positive=True, maximum=1.0),
        joint_velocity_scale=section.number('joint_velocity_scale', positive=True,
                                            maximum=1.0),
        state_margin=section.number('state_margin', minimum=0.0, maximum=1.0))
    if rollout.smoothing_window % 2 == 0:
        raise section.error('smoothing_window', f'must be odd, got {rollout.smoothing_window}')
    section.finish()
    reader.finish()
    return PolicyConfig(data, virtual, model, training, rollout)
