"""The behaviour-cloning policy: an MLP with its normalisation, and its checkpoint file.

State: the tool position relative to the target pulley's groove centre, base axes,
`pulley_p_tool = base_p_tool - base_p_pulley` (m), the paper's state; with `model.state:
position_and_progress` also the progress, the policy steps taken so far times the step
length (m, the arc length of a demonstration's path so far): the path's phase, without
which a swing that comes back through the same positions is not a function of the state.
Action: the tool pose one step ahead in the base frame. The network outputs, normalised,
the position *displacement* to that pose (3) and its orientation in the 6D representation
(6, `tool_path.rotation_to_6d`); the action's position is `base_p_tool + displacement`.
Predicting the displacement rather than the absolute position keeps the step's resolution
at the scale of a step (millimetres) instead of the workspace (decimetres), and makes "stay
here" (zero displacement, what the end of every demonstration teaches) exactly
representable.

Checkpoints are safetensors files (weights only: no pickled code runs on load) holding
the network's float32 tensors, the normalisation statistics as float64 tensors, and in
the metadata the format name and version, the full configuration (JSON) and a training
summary (JSON). `Policy.load` refuses a file that is missing, not safetensors (e.g.
truncated), of another format or version, or whose tensors do not match the network its
configuration describes, with a CheckpointError naming the file and the problem.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from safetensors import SafetensorError, safe_open
from safetensors.torch import save_file
from torch import nn

from bc_policy.policy_config import ModelSettings, PolicyConfig, policy_config_from_dict
from belt_description.config import ConfigError

CHECKPOINT_FORMAT = 'bc_policy.policy'
# 2: the state may hold the progress (model.state); 3: training.keep; 4: data.pulley
CHECKPOINT_VERSION = '4'
# Versions read. A version 2 checkpoint was trained keeping its best validation network;
# versions 2 and 3 on states relative to the nominal pulley.
READ_VERSIONS = ('2', '3', CHECKPOINT_VERSION)
POSITION = slice(0, 3)  # the state's position part; a fourth entry is the progress
OUTPUT_SIZE = 9  # displacement (3) + 6D orientation (6)
# Standard deviations below these are treated as these (a constant output, e.g. a fixed
# orientation, must not blow its normalisation up).
STD_FLOOR = np.array([1e-6] * 3 + [1e-3] * 6)
STATE_STD_FLOOR = 1e-4


class CheckpointError(ValueError):
    """A policy checkpoint cannot be used; the message names the file and the problem."""


def policy_state(model: ModelSettings, pulley_p_tool: np.ndarray, progress: np.ndarray
                 ) -> np.ndarray:
    """The network's state (B, S) of tool positions (B, 3) relative to the pulley and the
    arc lengths (B,) travelled so far, as `model.state` says."""
    pulley_p_tool = np.asarray(pulley_p_tool, dtype=float).reshape(-1, 3)
    if model.state == 'position':
        return pulley_p_tool
    return np.column_stack([pulley_p_tool, np.asarray(progress, dtype=float).ravel()])


class PolicyNetwork(nn.Module):

    def __init__(self, hidden_layers: tuple[int, ...], state_size: int) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        width = state_size
        for hidden in hidden_layers:
            layers += [nn.Linear(width, hidden), nn.SiLU()]
            width = hidden
        layers.append(nn.Linear(width, OUTPUT_SIZE))
        self.layers = nn.Sequential(*layers)

    def forward(self, normalised_state: torch.Tensor) -> torch.Tensor:
        return self.layers(normalised_state)


@dataclass(frozen=True)
class Normalisation:
    state_mean: np.ndarray   # (S,)
    state_std: np.ndarray    # (S,)
    output_mean: np.ndarray  # (9,)
    output_std: np.ndarray   # (9,)
    state_low: np.ndarray    # (S,) smallest training state per entry (m)
    state_high: np.ndarray   # (S,) largest
    end_progress: np.ndarray  # (1,) progress (m) at which the shortest demonstration ends

    FIELDS = ('state_mean', 'state_std', 'output_mean', 'output_std', 'state_low',
              'state_high', 'end_progress')

    @staticmethod
    def sizes(state_size: int) -> dict[str, int]:
        return {'state_mean': state_size, 'state_std': state_size, 'output_mean': OUTPUT_SIZE,
                'output_std': OUTPUT_SIZE, 'state_low': state_size, 'state_high': state_size,
                'end_progress': 1}

    @staticmethod
    def fit(states: np.ndarray, outputs: np.ndarray, state_noise: np.ndarray,
            end_progress: float) -> Normalisation:
        """Statistics of the training states and outputs; the noise added to states in
        training (per state entry) widens the state and displacement spreads accordingly."""
        state_std = np.sqrt(states.std(axis=0) ** 2 + state_noise ** 2)
        output_std = outputs.std(axis=0)
        output_std[:3] = np.sqrt(output_std[:3] ** 2 + state_noise[POSITION] ** 2)
        return Normalisation(states.mean(axis=0), np.maximum(state_std, STATE_STD_FLOOR),
                             outputs.mean(axis=0), np.maximum(output_std, STD_FLOOR),
                             states.min(axis=0), states.max(axis=0),
                             np.array([end_progress]))

    def distance_outside(self, pulley_p_tool: np.ndarray) -> np.ndarray:
        """How far (m) each tool position lies outside the box of the training states'
        positions (0 inside)."""
        below = np.maximum(self.state_low[POSITION] - pulley_p_tool, 0.0)
        above = np.maximum(pulley_p_tool - self.state_high[POSITION], 0.0)
        return np.linalg.norm(below + above, axis=-1)


class Policy:
    """A trained network with its normalisation and configuration."""

    def __init__(self, config: PolicyConfig, network: PolicyNetwork,
                 normalisation: Normalisation, summary: dict | None = None) -> None:
        self.config = config
        self.network = network.eval()
        self.normalisation = normalisation
        self.summary = dict(summary or {})
        n = normalisation
        self._state_mean = torch.tensor(n.state_mean, dtype=torch.float32)
        self._state_std = torch.tensor(n.state_std, dtype=torch.float32)
        self._output_mean = torch.tensor(n.output_mean, dtype=torch.float32)
        self._output_std = torch.tensor(n.output_std, dtype=torch.float32)

    @property
    def uses_progress(self) -> bool:
        return self.config.model.state == 'position_and_progress'

    def state(self, pulley_p_tool: np.ndarray, progress: np.ndarray) -> np.ndarray:
        return policy_state(self.config.model, pulley_p_tool, progress)

    def normalise_state(self, state: torch.Tensor) -> torch.Tensor:
        return (state - self._state_mean) / self._state_std

    def normalise_output(self, output: torch.Tensor) -> torch.Tensor:
        return (output - self._output_mean) / self._output_std

    def predict(self, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(displacement (B, 3) m, 6D orientation (B, 6)) for states (B, S) (`state`)."""
        size = self.config.model.state_size
        states = torch.as_tensor(np.asarray(state, dtype=np.float32).reshape(-1, size))
        with torch.inference_mode():
            output = self.network(self.normalise_state(states)) * self._output_std \
                + self._output_mean
        output = output.numpy().astype(float)
        return output[:, :3], output[:, 3:]

    # -- checkpoints ---------------------------------------------------------------------

    def save(self, path: Path | str) -> None:
        """Write the checkpoint (atomically: a crash leaves the old file or none)."""
        path = Path(path)
        tensors = {f'network.{name}': tensor.detach().to(torch.float32).contiguous()
                   for name, tensor in self.network.state_dict().items()}
        for field in Normalisation.FIELDS:
            tensors[f'normalisation.{field}'] = torch.tensor(
                getattr(self.normalisation, field), dtype=torch.float64)
        metadata = {'format': CHECKPOINT_FORMAT, 'version': CHECKPOINT_VERSION,
                    'config': json.dumps(self.config.to_dict()),
                    'summary': json.dumps(self.summary)}
        path.parent.mkdir(parents=True, exist_ok=True)
        partial = path.with_name(path.name + '.partial')
        save_file(tensors, partial, metadata=metadata)
        os.replace(partial, path)

    @classmethod
    def load(cls, path: Path | str) -> Policy:
        path = Path(path)
        if not path.is_file():
            raise CheckpointError(f'{path}: policy checkpoint does not exist')
        try:
            with safe_open(path, framework='pt') as handle:
                metadata = handle.metadata() or {}
                tensors = {key: handle.get_tensor(key) for key in handle.keys()}
        except (SafetensorError, OSError, ValueError, RuntimeError) as error:
            raise CheckpointError(f'{path}: not a readable safetensors checkpoint (truncated '
                                  f'or not written by bc_policy): {error}') from None
        if metadata.get('format') != CHECKPOINT_FORMAT:
            raise CheckpointError(f'{path}: format is {metadata.get("format")!r}, expected '
                                  f'{CHECKPOINT_FORMAT!r}')
        if metadata.get('version') not in READ_VERSIONS:
            raise CheckpointError(f'{path}: checkpoint version {metadata.get("version")!r}, '
                                  f'this bc_policy reads versions {", ".join(READ_VERSIONS)}')
        try:
            stored = json.loads(metadata['config'])
            if metadata['version'] == '2' and isinstance(stored.get('training'), dict):
                stored['training'].setdefault('keep', 'best_validation')
            if metadata['version'] in ('2', '3') and isinstance(stored.get('data'), dict):
                stored['data'].setdefault('pulley', 'nominal')
            config = policy_config_from_dict(stored, f'{path} (stored configuration)')
            summary = json.loads(metadata.get('summary', '{}'))
        except (KeyError, json.JSONDecodeError) as error:
            raise CheckpointError(f'{path}: metadata holds no readable configuration: '
                                  f'{error}') from None
        except ConfigError as error:
            raise CheckpointError(f'{path}: stored configuration is invalid: '
                                  f'{error.key}: {error.problem}') from None
        network = PolicyNetwork(config.model.hidden_layers, config.model.state_size)
        expected = {f'network.{name}': tuple(tensor.shape)
                    for name, tensor in network.state_dict().items()}
        expected.update({f'normalisation.{field}': (size,) for field, size in
                         Normalisation.sizes(config.model.state_size).items()})
        missing = sorted(set(expected) - set(tensors))
        unexpected = sorted(set(tensors) - set(expected))
        if missing or unexpected:
            raise CheckpointError(f'{path}: tensors do not match the network of its '
                                  f'configuration (hidden layers {list(config.model.hidden_layers)}'
                                  f'): missing {missing}, unexpected {unexpected}')
        for name, shape in expected.items():
            if tuple(tensors[name].shape) != shape:
                raise CheckpointError(f'{path}: tensor {name} has shape '
                                      f'{list(tensors[name].shape)}, the configured network '
                                      f'(hidden layers {list(config.model.hidden_layers)}) '
                                      f'needs {list(shape)}')
            if not torch.all(torch.isfinite(tensors[name])):
                raise CheckpointError(f'{path}: tensor {name} holds NaN or infinite values')
        network.load_state_dict({name.removeprefix('network.'): tensor.to(torch.float32)
                                 for name, tensor in tensors.items()
                                 if name.startswith('network.')})
        normalisation = Normalisation(**{
            field: tensors[f'normalisation.{field}'].numpy().astype(float)
            for field in Normalisation.FIELDS})
        return cls(config, network, normalisation, summary)
