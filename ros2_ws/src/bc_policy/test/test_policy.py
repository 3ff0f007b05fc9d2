"""Behaviour cloning on synthetic demonstrations: accuracy on held-out demonstrations,
checkpoints, rollout into a timed path and a joint trajectory."""

import dataclasses
import json

import numpy as np
import pytest
import torch
from safetensors import safe_open
from safetensors.torch import save_file
from scipy.spatial.transform import Rotation

from bc_policy import synthetic
from bc_policy.demonstrations import Demonstration
from bc_policy.model import CheckpointError, Policy
from bc_policy.policy_config import PULLEYS, load_policy_config
from bc_policy.rollout import (
    PathGenerationError,
    Rollout,
    generate,
    joint_trajectory,
    reference_path,
    rollout,
)
from bc_policy.tool_path import ToolPath, rotation_to_6d
from bc_policy.training import build_samples, evaluate, split_by_demonstration, train, training_set
from belt_common.kinematics import Kinematics
from belt_description.task_board import load_task_board


@pytest.fixture(scope='module')
def setting():
    board, kinematics = load_task_board(), Kinematics()
    base_T_home = kinematics.frame_pose(kinematics.config.home)
    task = synthetic.task_from_board(board, Rotation.from_matrix(base_T_home[:3, :3]).as_quat(),
                                     start_spread=0.005)
    config = load_policy_config()
    # Small and quick: a few seconds of training on 2 cores shared with other jobs.
    config = config.replace('model', hidden_layers=(64, 64, 64))
    config = config.replace('training', max_epochs=150)
    return {'board': board, 'kinematics': kinematics, 'task': task, 'config': config,
            'pulley': board.base_T_pulley(board.target)[:3, 3], 'home': base_T_home}


@pytest.fixture(scope='module')
def trained(setting):
    demonstrations = synthetic.demonstrations(setting['task'], 25, seed=3)
    # 20 to train on, 2 to choose the checkpoint by, 3 never seen at all.
    policy, report = train(demonstrations[:20], demonstrations[20:22], setting['pulley'],
                           setting['config'], progress=False)
    return policy, report, demonstrations[22:]


def test_policy_reproduces_held_out_demonstrations_within_2_mm(setting, trained):
    policy, report, held_out = trained
    rows = evaluate(policy, held_out, setting['pulley'])
    assert all(row['converged'] for row in rows)
    for row in rows:
        assert row['rmse_mm'] < 2.0, row
        assert row['frechet_mm'] < 4.0, row
        assert row['end_error_mm'] < 2.0, row
        assert row['end_orientation_error_deg'] < 0.5, row
    assert report.validation_rmse_mm < 2.0
    assert report.kept_epoch <= report.epochs <= setting['config'].training.max_epochs
    assert report.train_seconds < 60.0


def test_checkpoint_round_trip_gives_identical_outputs(setting, trained, tmp_path):
    policy, _, held_out = trained
    path = tmp_path / 'policy.safetensors'
    policy.save(path)
    loaded = Policy.load(path)
    states = np.random.default_rng(0).uniform(-0.1, 0.15,
                                              (50, policy.config.model.state_size))
    for a, b in zip(policy.predict(states), loaded.predict(states)):
        np.testing.assert_array_equal(a, b)
    assert loaded.config == policy.config
    assert loaded.summary == json.loads(json.dumps(policy.summary))
    for field in ('state_mean', 'state_std', 'output_mean', 'output_std', 'state_low',
                  'state_high'):
        np.testing.assert_array_equal(getattr(loaded.normalisation, field),
                                      getattr(policy.normalisation, field))
    start = setting['home']
    first, second = rollout(policy, start, setting['pulley']), rollout(loaded, start,
                                                                        setting['pulley'])
    np.testing.assert_array_equal(first.base_p_tool, second.base_p_tool)
    assert not list(tmp_path.glob('*.partial'))


def rewrite(source, target, metadata_changes=None, drop=None, reshape=None):
    with safe_open(source, framework='pt') as handle:
        metadata = dict(handle.metadata())
        tensors = {key: handle.get_tensor(key) for key in handle.keys()}
    metadata.update(metadata_changes or {})
    if drop:
        del tensors[drop]
    if reshape:
        tensors[reshape] = torch.zeros(7, 3)
    save_file(tensors, target, metadata=metadata)
    return target


def test_missing_truncated_and_mismatched_checkpoints_are_refused(trained, tmp_path):
    policy = trained[0]
    good = tmp_path / 'good.safetensors'
    policy.save(good)
    with pytest.raises(CheckpointError, match='missing.safetensors: policy checkpoint does '
                                              'not exist'):
        Policy.load(tmp_path / 'missing.safetensors')
    truncated = tmp_path / 'truncated.safetensors'
    truncated.write_bytes(good.read_bytes()[:len(good.read_bytes()) // 2])
    with pytest.raises(CheckpointError, match='truncated.safetensors: not a readable '
                                              'safetensors checkpoint'):
        Policy.load(truncated)
    junk = tmp_path / 'junk.safetensors'
    junk.write_bytes(b'\x00' * 64)
    with pytest.raises(CheckpointError, match='not a readable safetensors'):
        Policy.load(junk)

    config = policy.config.to_dict()
    config['model']['hidden_layers'] = [32, 32]
    wider = rewrite(good, tmp_path / 'other_network.safetensors',
                    {'config': json.dumps(config)})
    with pytest.raises(CheckpointError, match=r'other_network.safetensors: tensors do not '
                                              r'match the network of its configuration'):
        Policy.load(wider)
    reshaped = rewrite(good, tmp_path / 'reshaped.safetensors',
                       reshape='network.layers.0.weight')
    with pytest.raises(CheckpointError, match=r'tensor network.layers.0.weight has shape '
                                              r'\[7, 3\].*needs \[64, 4\]'):
        Policy.load(reshaped)
    dropped = rewrite(good, tmp_path / 'dropped.safetensors', drop='normalisation.state_std')
    with pytest.raises(CheckpointError, match=r"missing \['normalisation.state_std'\]"):
        Policy.load(dropped)
    other_format = rewrite(good, tmp_path / 'format.safetensors', {'format': 'lerobot'})
    with pytest.raises(CheckpointError, match="format is 'lerobot'"):
        Policy.load(other_format)
    older = rewrite(good, tmp_path / 'older.safetensors', {'version': '1'})
    with pytest.raises(CheckpointError, match="version '1', this bc_policy reads versions "
                                              "2, 3, 4"):
        Policy.load(older)
    newer = rewrite(good, tmp_path / 'newer.safetensors', {'version': '5'})
    with pytest.raises(CheckpointError, match="version '5'"):
        Policy.load(newer)
    # Version 2 stored no training.keep: such a policy was kept by its validation RMSE;
    # versions 2 and 3 no data.pulley: they were trained relative to the nominal pulley.
    version_2 = policy.config.to_dict()
    del version_2['training']['keep'], version_2['data']['pulley']
    previous = Policy.load(rewrite(good, tmp_path / 'version_2.safetensors',
                                   {'version': '2', 'config': json.dumps(version_2)}))
    assert previous.config.training.keep == 'best_validation'
    assert previous.config.data.pulley == 'nominal'
    assert previous.config.model == policy.config.model
    version_3 = policy.config.to_dict()
    del version_3['data']['pulley']
    previous = Policy.load(rewrite(good, tmp_path / 'version_3.safetensors',
                                   {'version': '3', 'config': json.dumps(version_3)}))
    assert previous.config.data.pulley == 'nominal'
    assert previous.config.training == policy.config.training
    config['model']['hidden_layers'] = [64, 64, 64]
    config['rollout']['max_steps'] = -1
    invalid = rewrite(good, tmp_path / 'invalid.safetensors', {'config': json.dumps(config)})
    with pytest.raises(CheckpointError, match='stored configuration is invalid: '
                                              'rollout.max_steps: must be >= 2'):
        Policy.load(invalid)


def test_rollout_becomes_a_timed_path_and_a_joint_trajectory(setting, trained):
    policy = trained[0]
    kinematics, settings = setting['kinematics'], policy.config.rollout
    start = setting['home']
    path, joint_path, result = generate(policy, start, setting['pulley'], kinematics,
                                        kinematics.config.home)
    # The task's start is 41 mm from its goal: ~26 steps of the policy.
    assert result.converged and 20 < result.steps < settings.max_steps
    np.testing.assert_allclose(path.base_p_tool[0], start[:3, 3], atol=1e-12)
    np.testing.assert_allclose(path.rotations[0].as_matrix(), start[:3, :3], atol=1e-9)
    # Ends where the task ends: the groove plane, beyond the pulley (synthetic goal).
    assert np.linalg.norm(path.base_p_tool[-1] - setting['board'].base_p_goal) < 2e-3
    # Minimum-jerk timing: at rest at both ends, peak speed at most max_tool_speed, the
    # poses sample_period apart (the last interval may be up to 1.5 periods).
    speeds = np.linalg.norm(np.diff(path.base_p_tool, axis=0), axis=1) / np.diff(path.times)
    assert speeds.max() <= settings.max_tool_speed * 1.01
    assert speeds[0] < 0.1 * settings.max_tool_speed and speeds[-1] < 0.1 * settings.max_tool_speed
    np.testing.assert_allclose(np.diff(path.times)[:-1], settings.sample_period, rtol=1e-6)
    # The joint trajectory reaches every pose of the path, within the velocity limits.
    np.testing.assert_array_equal(joint_path.times, path.times)
    for q, pose in zip(joint_path.positions, path.matrices()):
        reached = kinematics.frame_pose(q)
        assert np.linalg.norm(reached[:3, 3] - pose[:3, 3]) < 2e-5
    limits = kinematics.config.urdf_limits.velocity * settings.joint_velocity_scale
    joint_speeds = (np.abs(np.diff(joint_path.positions, axis=0))
                    / np.diff(joint_path.times)[:, None])
    assert np.all(joint_speeds <= limits)
    np.testing.assert_allclose(joint_path.positions[0], kinematics.config.home, atol=1e-4)


def test_reference_path_is_smoothed_with_its_ends_kept(trained):
    policy = trained[0]
    settings = policy.config.rollout
    rng = np.random.default_rng(4)
    straight = np.linspace([0.7, 0.0, 0.15], [0.8, 0.0, 0.05], 60)
    jittered = straight + rng.normal(0.0, 2e-4, straight.shape)
    jittered[0], jittered[-1] = straight[0], straight[-1]
    down = rotation_to_6d(Rotation.from_euler('x', np.full((60, 1), np.pi)))
    path = reference_path(Rollout(jittered, down, True), settings)
    np.testing.assert_allclose(path.base_p_tool[[0, -1]], straight[[0, -1]], atol=1e-12)
    # Distance from the straight line shrinks (the filter removes most of the jitter).
    direction = (straight[-1] - straight[0]) / np.linalg.norm(straight[-1] - straight[0])
    def off_line(points):
        relative = points - straight[0]
        return np.linalg.norm(relative - np.outer(relative @ direction, direction), axis=1)
    assert off_line(path.base_p_tool).mean() < 0.6 * off_line(jittered).mean()


def test_bad_requests_give_clear_errors(setting, trained):
    policy, kinematics = trained[0], setting['kinematics']
    far_pulley = setting['pulley'] + [1.2, 0.0, 0.3]
    with pytest.raises(PathGenerationError, match='outside the states the policy was trained on'):
        rollout(policy, setting['home'], far_pulley)
    with pytest.raises(PathGenerationError, match='NaN'):
        rollout(policy, setting['home'], np.array([np.nan, 0.0, 0.0]))
    hurried = Policy(policy.config.replace('rollout', max_steps=5), policy.network,
                     policy.normalisation)
    with pytest.raises(PathGenerationError, match='did not arrive within 5 steps'):
        rollout(hurried, setting['home'], setting['pulley'])
    # A path 2 m away from the base is out of the UR10e's reach (IK refuses it).
    result = rollout(policy, setting['home'], setting['pulley'])
    path = reference_path(result, policy.config.rollout)
    moved = ToolPath(path.times, path.base_p_tool + [1.5, 0.0, 0.0], path.base_q_tool)
    with pytest.raises(PathGenerationError, match="out of the robot's reach"):
        joint_trajectory(moved, kinematics, kinematics.config.home, 0.5)


def test_training_is_seeded(setting):
    demonstrations = synthetic.demonstrations(setting['task'], 4, seed=9)
    config = setting['config'].replace('training', max_epochs=3, evaluate_every=1)
    config = config.replace('model', hidden_layers=(16,))
    first, _ = train(demonstrations[:3], demonstrations[3:], setting['pulley'], config, False)
    second, _ = train(demonstrations[:3], demonstrations[3:], setting['pulley'], config, False)
    for (name, a), b in zip(first.network.state_dict().items(),
                            second.network.state_dict().values()):
        assert torch.equal(a, b), name


def test_training_keeps_the_final_or_the_best_validation_network(setting):
    demonstrations = synthetic.demonstrations(setting['task'], 4, seed=9)
    config = setting['config'].replace('training', max_epochs=12, evaluate_every=2,
                                       patience=100)
    config = config.replace('model', hidden_layers=(16,))
    final, final_report = train(demonstrations[:3], demonstrations[3:], setting['pulley'],
                                config.replace('training', keep='final'), False)
    best, best_report = train(demonstrations[:3], demonstrations[3:], setting['pulley'],
                              config.replace('training', keep='best_validation'), False)
    # Both trained the same 12 epochs and evaluated after every second one.
    assert final_report.history == best_report.history
    rmse = [row['validation_rmse_mm'] for row in final_report.history]
    assert [row['epoch'] for row in final_report.history] == list(range(2, 13, 2))
    assert (final_report.kept_epoch, final_report.validation_rmse_mm) == (12, rmse[-1])
    assert best_report.kept_epoch == 2 * (int(np.argmin(rmse)) + 1)
    assert best_report.validation_rmse_mm == min(rmse)
    # The kept networks roll out to the RMSE their reports give.
    from bc_policy.training import validation_rmse
    for policy, report in ((final, final_report), (best, best_report)):
        assert validation_rmse(policy, demonstrations[3:], setting['pulley']) == \
            pytest.approx(report.validation_rmse_mm, rel=1e-6)


def test_samples_teach_one_step_ahead_and_stopping(setting):
    demonstration = synthetic.demonstrations(setting['task'], 1, seed=0)[0]
    data = setting['config'].data
    samples = build_samples([demonstration], setting['pulley'], data)
    steps = np.linalg.norm(samples.base_p_next - samples.base_p_tool, axis=1)
    moving = steps[:-data.end_repeats]
    # Every step is step_length long (the last one shorter), then end_repeats of staying.
    # (Chords of step_length arcs: 0.6 % shorter where the task's short path turns most.)
    np.testing.assert_allclose(moving[:-1], data.step_length, rtol=1e-2)
    assert 0.0 < moving[-1] <= data.step_length
    np.testing.assert_array_equal(steps[-data.end_repeats:], 0.0)
    np.testing.assert_allclose(samples.pulley_p_tool, samples.base_p_tool - setting['pulley'])


def test_validation_split_is_by_demonstration_and_virtual_data_never_sees_it(setting):
    down = Rotation.from_matrix(setting['home'][:3, :3]).as_quat()
    humans = []
    for index in range(10):
        reference = synthetic.offline_path(setting['task'], setting['task'].base_p_start
                                           + [0.001 * index, 0.0, 0.0])
        # A constant correction of its own in y tells where a virtual path's came from.
        corrected = ToolPath(reference.times, reference.base_p_tool + [0.0, 1e-4 * (index + 1),
                                                                       0.0],
                             np.tile(down, (len(reference), 1)))
        humans.append(Demonstration(f'human_{index}', corrected,
                                    ToolPath(reference.times, reference.base_p_tool,
                                             corrected.base_q_tool)))
    offline = synthetic.offline_paths(setting['task'], 5, seed=2)
    data = training_set(humans, offline, setting['config'].replace('virtual', count=40))
    validation = {d.name for d in data.validation}
    assert len(validation) == 2 and not validation & {d.name for d in data.train}
    assert len(data.train) == 8 + 40
    allowed = {1e-4 * (int(name.split('_')[1]) + 1) for name in
               {d.name for d in data.train if d.name.startswith('human')}}
    for virtual in data.virtual:
        y = virtual.demonstration.correction[:, 1]
        assert any(np.allclose(y, value, atol=1e-12) for value in allowed)
    train_indices, validation_indices = split_by_demonstration(10, 0.2, seed=0)
    assert sorted(train_indices + validation_indices) == list(range(10))
    assert split_by_demonstration(10, 0.2, seed=0) == (train_indices, validation_indices)
    with pytest.raises(ValueError, match='at least 2'):
        split_by_demonstration(1, 0.2, seed=0)


def test_only_the_progress_state_reproduces_a_swing_that_comes_back(setting):
    """Out along +y and back through the same positions, then on to the goal: the paper's
    state (position alone) sees one state with opposite next steps and cannot follow; with
    the arc length travelled so far in the state the policy reproduces it."""
    swings = synthetic.swing_demonstrations(setting['task'], 16, seed=5, spread=0.001)
    errors = {}
    for state in ('position', 'position_and_progress'):
        # A batch of 64 of the ~700 samples: about 1600 updates in the 150 epochs.
        config = setting['config'].replace('model', state=state).replace('training',
                                                                          batch_size=64)
        policy, _ = train(swings[:12], swings[12:13], setting['pulley'], config,
                          progress=False)
        rows = evaluate(policy, swings[13:], setting['pulley'])
        errors[state] = max(row['rmse_mm'] for row in rows)
    print(f'swing RMSE on unseen demonstrations (mm): {errors}')
    assert errors['position_and_progress'] < 2.0
    assert errors['position'] > 5.0


def test_states_relative_to_each_measured_pulley_end_on_an_unseen_instances_pulley(setting):
    """The person seats the belt on the pulley where it really is, millimetres off the
    model. With each demonstration's measured pulley in its state (`data.pulley:
    measured`) the policy ends on an unseen instance's pulley; relative to the nominal
    pulley every instance looks the same, and it ends where they do on average."""
    rng = np.random.default_rng(11)
    task = setting['task']
    training_offsets = [np.append(rng.uniform(-0.003, 0.003, 2), 0.0) for _ in range(13)]
    unseen_offsets = [np.array([0.0025, 0.0, 0.0]), np.array([0.0, -0.0025, 0.0]),
                      np.array([-0.002, 0.002, 0.0])]
    demonstrations = []
    for index, offset in enumerate(training_offsets + unseen_offsets):
        instance = dataclasses.replace(task, base_p_goal=task.base_p_goal + offset)
        start = task.base_p_start + rng.uniform(-0.005, 0.005, 3)
        demonstrations.append(Demonstration(f'instance_{index}',
                                            synthetic.offline_path(instance, start),
                                            base_p_pulley=setting['pulley'] + offset))
    end_errors = {}
    for pulley in PULLEYS:
        config = setting['config'].replace('data', pulley=pulley)
        policy, _ = train(demonstrations[:12], demonstrations[12:13], setting['pulley'],
                          config, progress=False)
        assert policy.summary['pulley'] == pulley
        end_errors[pulley] = [row['end_error_mm'] for row in
                              evaluate(policy, demonstrations[13:], setting['pulley'])]
    print(f'end error on unseen instances (mm): {end_errors}')
    assert max(end_errors['measured']) < 1.0
    assert min(end_errors['nominal']) > 1.5
