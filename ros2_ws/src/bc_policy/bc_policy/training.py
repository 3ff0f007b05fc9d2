"""Behaviour cloning (paper III.D): training samples, the MSE training loop, validation by
rollout, and the evaluation of a policy against demonstrations. No rclpy.

Samples. Every demonstration is trimmed of its still ends and resampled every
`step_length` metres of arc length (`ToolPath.by_arc_length`); sample k pairs the state
`base_p_k - base_p_pulley` (the demonstration's measured pulley with `data.pulley:
measured`, else the nominal; with `model.state: position_and_progress`, and the progress
`k * step_length`, the path's phase in policy steps) with the action "pose k + 1" (its
displacement and 6D orientation); the final pose is also its own action, `end_repeats`
times, so arriving means stopping.

Training. Adam on the MSE of the normalised outputs, mini-batches in a seeded order,
cosine learning-rate decay. Each batch's states get Gaussian noise (`state_noise` on the
position, `progress_noise` on the progress) while their targets stay the demonstration's
next pose, so the policy learns to steer back onto
the demonstrated paths from states near them (rollouts otherwise drift off the data).
Every `evaluate_every` epochs (and after the last) the policy is rolled out from the start
of each validation demonstration and compared with it (RMSE after arc-length resampling,
mm). Which network is kept is `keep`: `final`, the one at the end of the learning-rate
schedule; `best_validation`, the one with the lowest mean, training stopping after
`patience` evaluations without improvement. Validation demonstrations are whole
demonstrations never trained on.

Why `final` is the default: with two validation demonstrations the lowest RMSE is a noisy
pick among networks still trained at a high learning rate, which seated the belt less
often than the network at the end of the schedule (docs/BC_POLICY.md, "Which network is
kept").
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass, field

import numpy as np
import torch
from scipy.spatial.transform import Rotation
from tqdm import tqdm

from bc_policy import metrics
from bc_policy.demonstrations import Demonstration, trim_still_ends
from bc_policy.model import Normalisation, Policy, PolicyNetwork, policy_state
from bc_policy.policy_config import DataSettings, PolicyConfig
from bc_policy.rollout import rollout_batch
from bc_policy.tool_path import ToolPath, rotation_from_6d, rotation_to_6d
from bc_policy.virtual import VirtualDemonstration, virtual_demonstrations


@dataclass(frozen=True)
class Samples:
    pulley_p_tool: np.ndarray   # (M, 3) the state's position relative to the pulley
    base_p_pulley: np.ndarray   # (M, 3) that pulley (its demonstration's)
    progress: np.ndarray        # (M,) the phase: steps from the path's start * step_length (m)
    base_p_tool: np.ndarray     # (M, 3) the state's absolute position
    base_p_next: np.ndarray     # (M, 3) the action's position
    next_6d: np.ndarray         # (M, 6) the action's orientation
    demonstration: np.ndarray   # (M,) index of the demonstration each sample comes from
    end_progress: float         # progress at which the shortest demonstration ends (m)


def stepped_path(demonstration: Demonstration, settings: DataSettings) -> ToolPath:
    """The demonstration's corrected path, still ends trimmed, one sample per policy step."""
    trimmed = trim_still_ends(demonstration, settings.still_radius)
    return trimmed.corrected.by_arc_length(settings.step_length)


def demonstration_pulleys(demonstrations: list[Demonstration], nominal: np.ndarray,
                          settings: DataSettings) -> np.ndarray:
    """(D, 3) the pulley each demonstration's states are relative to (`data.pulley`)."""
    nominal = np.asarray(nominal, dtype=float)
    return np.array([d.base_p_pulley if settings.pulley == 'measured'
                     and d.base_p_pulley is not None else nominal for d in demonstrations])


def build_samples(demonstrations: list[Demonstration], base_p_pulley: np.ndarray,
                  settings: DataSettings) -> Samples:
    """Samples of every demonstration; `base_p_pulley` the nominal pulley."""
    pulleys = demonstration_pulleys(demonstrations, base_p_pulley, settings)
    parts, ends = [], []
    for index, demonstration in enumerate(demonstrations):
        path = stepped_path(demonstration, settings)
        ends.append((len(path) - 1) * settings.step_length)
        p, r6 = path.base_p_tool, rotation_to_6d(path.rotations)
        repeats = settings.end_repeats
        current = np.concatenate([p[:-1], np.repeat(p[-1:], repeats, axis=0)])
        # The phase counts steps, as the rollout does, also while it stands at the end.
        progress = np.arange(len(current)) * settings.step_length
        following = np.concatenate([p[1:], np.repeat(p[-1:], repeats, axis=0)])
        following_6d = np.concatenate([r6[1:], np.repeat(r6[-1:], repeats, axis=0)])
        parts.append((current, progress, following, following_6d,
                      np.full(len(current), index)))
    current, progress, following, following_6d, owner = (np.concatenate(column)
                                                         for column in zip(*parts))
    return Samples(current - pulleys[owner], pulleys[owner], progress, current, following,
                   following_6d, owner, min(ends))


@dataclass(frozen=True)
class TrainingSet:
    train: list[Demonstration]        # human (training part) + virtual
    validation: list[Demonstration]   # human only, never trained on nor used for virtual
    virtual: list[VirtualDemonstration]


def training_set(human: list[Demonstration], offline_paths: list[ToolPath],
                 config: PolicyConfig) -> TrainingSet:
    """Split the human demonstrations by demonstration (seeded), then make
    `virtual.count` virtual ones from the offline paths plus the offline references and
    pure corrections of the *training* human demonstrations only, so nothing of a
    validation demonstration reaches training. Still ends are trimmed first, so a
    correction's normalised time runs over the motion, not over the idle recording."""
    human = [trim_still_ends(d, config.data.still_radius) for d in human]
    train_indices, validation_indices = split_by_demonstration(
        len(human), config.training.validation_fraction, config.training.seed)
    train_human = [human[i] for i in train_indices]
    references = [d.offline for d in train_human if d.offline is not None]
    virtual = virtual_demonstrations(list(offline_paths) + references, train_human,
                                     config.virtual.count, config.virtual.seed,
                                     config.virtual.fit)
    return TrainingSet(train_human + [v.demonstration for v in virtual],
                       [human[i] for i in validation_indices], virtual)


def split_by_demonstration(count: int, fraction: float, seed: int) -> tuple[list[int],
                                                                            list[int]]:
    """Seeded (train, validation) indices; at least one of each when count >= 2."""
    if count < 2:
        raise ValueError(f'a validation split needs at least 2 demonstrations, got {count}')
    order = np.random.default_rng(seed).permutation(count)
    held_out = min(max(1, int(round(fraction * count))), count - 1)
    return sorted(order[held_out:].tolist()), sorted(order[:held_out].tolist())


@dataclass
class TrainingReport:
    epochs: int = 0
    kept_epoch: int = 0
    validation_rmse_mm: float = float('inf')  # of the kept network
    train_seconds: float = 0.0
    history: list[dict] = field(default_factory=list)  # per evaluation

    def summary(self) -> dict:
        return {'epochs': self.epochs, 'kept_epoch': self.kept_epoch,
                'validation_rmse_mm': self.validation_rmse_mm,
                'train_seconds': round(self.train_seconds, 3)}


def _rollouts_from_starts(policy: Policy, demonstrations: list[Demonstration],
                          base_p_pulley: np.ndarray):
    """Rollouts from each demonstration's start, towards its own pulley (`data.pulley`;
    `base_p_pulley` the nominal one)."""
    paths = [stepped_path(d, policy.config.data) for d in demonstrations]
    starts = np.array([path.base_p_tool[0] for path in paths])
    start_rotations = Rotation.concatenate([path.rotations[0] for path in paths])
    pulleys = demonstration_pulleys(demonstrations, base_p_pulley, policy.config.data)
    return paths, rollout_batch(policy, starts, start_rotations, pulleys)


def validation_rmse(policy: Policy, demonstrations: list[Demonstration],
                    base_p_pulley: np.ndarray) -> float:
    """Mean RMSE (mm, after arc-length resampling) of rollouts from the demonstrations'
    starts against the demonstrations: the early-stopping metric."""
    paths, results = _rollouts_from_starts(policy, demonstrations, base_p_pulley)
    return 1000.0 * float(np.mean([metrics.rmse(r.base_p_tool, p.base_p_tool)
                                   for p, r in zip(paths, results)]))


def evaluate(policy: Policy, demonstrations: list[Demonstration],
             base_p_pulley: np.ndarray) -> list[dict]:
    """Roll the policy out from each demonstration's start (its first stepped pose) and
    compare with the demonstration: metrics in mm, orientation error in degrees, steps."""
    paths, results = _rollouts_from_starts(policy, demonstrations, base_p_pulley)
    report = []
    for demonstration, path, result in zip(demonstrations, paths, results):
        final = rotation_from_6d(result.rotation_6d[-1])
        report.append({
            'name': demonstration.name, 'steps': result.steps,
            'converged': bool(result.converged),
            **metrics.compare(result.base_p_tool, path.base_p_tool),
            'end_error_mm': 1000.0 * float(np.linalg.norm(result.base_p_tool[-1]
                                                          - path.base_p_tool[-1])),
            'end_orientation_error_deg': float(np.degrees(
                (final * path.rotations[-1].inv()).magnitude()[0]))})
    return report


def train(train_demonstrations: list[Demonstration],
          validation_demonstrations: list[Demonstration], base_p_pulley: np.ndarray,
          config: PolicyConfig, progress: bool = True) -> tuple[Policy, TrainingReport]:
    """Train a policy (module docstring); the returned one is the best by validation."""
    if not train_demonstrations or not validation_demonstrations:
        raise ValueError('training needs at least one training and one validation '
                         'demonstration')
    settings = config.training
    torch.set_num_threads(settings.threads)
    torch.manual_seed(settings.seed)
    generator = torch.Generator().manual_seed(settings.seed)
    started = time.perf_counter()
    base_p_pulley = np.asarray(base_p_pulley, dtype=float)
    samples = build_samples(train_demonstrations, base_p_pulley, config.data)
    outputs = np.concatenate([samples.base_p_next - samples.base_p_tool, samples.next_6d],
                             axis=1)
    state_size = config.model.state_size
    noise_scale = np.array([settings.state_noise] * 3 + [settings.progress_noise])[:state_size]
    states_array = policy_state(config.model, samples.pulley_p_tool, samples.progress)
    normalisation = Normalisation.fit(states_array, outputs, noise_scale, samples.end_progress)
    network = PolicyNetwork(config.model.hidden_layers, state_size)
    policy = Policy(config, network, normalisation)

    states = torch.tensor(states_array, dtype=torch.float32)
    noise_std = torch.tensor(noise_scale, dtype=torch.float32)
    next_positions = torch.tensor(samples.base_p_next - samples.base_p_pulley,
                                  dtype=torch.float32)
    next_6d = torch.tensor(samples.next_6d, dtype=torch.float32)
    optimiser = torch.optim.Adam(network.parameters(), lr=settings.learning_rate)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(
        optimiser, T_max=settings.max_epochs, eta_min=0.01 * settings.learning_rate)
    report = TrainingReport()
    best_state = copy.deepcopy(network.state_dict())
    evaluations_without_improvement = 0
    bar = tqdm(range(1, settings.max_epochs + 1), desc='train', unit='epoch',
               disable=not progress, dynamic_ncols=True)
    for epoch in bar:
        network.train()
        order = torch.randperm(len(states), generator=generator)
        total, batches = 0.0, 0
        for first in range(0, len(order), settings.batch_size):
            batch = order[first:first + settings.batch_size]
            noise = torch.randn(len(batch), state_size, generator=generator) * noise_std
            state = states[batch] + noise
            target = policy.normalise_output(torch.cat([next_positions[batch] - state[:, :3],
                                                        next_6d[batch]], dim=1))
            loss = torch.nn.functional.mse_loss(network(policy.normalise_state(state)), target)
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            total, batches = total + float(loss.detach()), batches + 1
        schedule.step()
        report.epochs = epoch
        if epoch % settings.evaluate_every and epoch != settings.max_epochs:
            continue
        network.eval()
        validation = validation_rmse(policy, validation_demonstrations, base_p_pulley)
        report.history.append({'epoch': epoch, 'train_loss': total / batches,
                               'validation_rmse_mm': validation})
        bar.set_postfix(loss=f'{total / batches:.2e}', val_rmse_mm=f'{validation:.2f}')
        if settings.keep == 'final':  # the last evaluation is after the last epoch
            report.validation_rmse_mm, report.kept_epoch = validation, epoch
        elif validation < report.validation_rmse_mm:
            report.validation_rmse_mm, report.kept_epoch = validation, epoch
            best_state = copy.deepcopy(network.state_dict())
            evaluations_without_improvement = 0
        else:
            evaluations_without_improvement += 1
            if evaluations_without_improvement >= settings.patience:
                break
    bar.close()
    if settings.keep == 'best_validation':
        network.load_state_dict(best_state)
    network.eval()
    report.train_seconds = time.perf_counter() - started
    summary = {**report.summary(), 'train_demonstrations': len(train_demonstrations),
               'validation_demonstrations': len(validation_demonstrations),
               'training_samples': len(states),
               'base_p_pulley': base_p_pulley.tolist(), 'pulley': config.data.pulley}
    return Policy(config, network, normalisation, summary), report
