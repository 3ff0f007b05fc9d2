"""`train` and `evaluate` end to end: a dataset export and a planner batch bag on disk, a
checkpoint out, metrics against held-out demonstrations."""

import json

import numpy as np
import yaml
from scipy.spatial.transform import Rotation

from bc_policy import evaluate, synthetic, train
from bc_policy.model import Policy
from bc_policy.policy_config import default_config_path
from belt_common.bags import BagWriter
from belt_common.kinematics import Kinematics
from belt_description.task_board import load_task_board
from belt_planner.batch import BATCH_QOS, TOPICS, PathResult, write_path


def write_export(directory, demonstrations):
    """The demonstrations as demo_recorder's export lays them out (the fields bc_policy
    reads, on one time grid)."""
    directory.mkdir(parents=True)
    for d in demonstrations:
        np.savez(directory / f'{d.name}.npz', t=d.corrected.times,
                 tool_position=d.corrected.base_p_tool, tool_orientation=d.corrected.base_q_tool,
                 correction=d.correction, offline_position=d.offline.base_p_tool)
    (directory / 'index.json').write_text(json.dumps({
        'format': 'belt_demo_dataset', 'version': 1, 'rate_hz': 20.0, 'skipped': [],
        'episodes': [{'file': f'{d.name}.npz'} for d in demonstrations]}))
    return directory


def test_train_then_evaluate(tmp_path, capsys):
    board, kinematics = load_task_board(), Kinematics()
    home = kinematics.frame_pose(kinematics.config.home)
    task = synthetic.task_from_board(board, Rotation.from_matrix(home[:3, :3]).as_quat(),
                                     start_spread=0.005)
    demonstrations = synthetic.demonstrations(task, 9, seed=8)
    dataset = write_export(tmp_path / 'dataset', demonstrations[:6])
    held_out = write_export(tmp_path / 'held_out', demonstrations[6:])
    bag_path = tmp_path / 'batch'
    with BagWriter(bag_path) as bag:
        for topic, msgtype in TOPICS.items():
            bag.add_topic(topic, msgtype, BATCH_QOS)
        for index, path in enumerate(synthetic.offline_paths(task, 4, seed=4)):
            result = PathResult(index, True, 'ok', path.times, np.zeros((len(path), 6)),
                                path.matrices(), np.zeros(len(path)), 0.0)
            write_path(bag, result, kinematics.config.joint_names, 'base_link',
                       10**18 + index * 10**6)
    config = yaml.safe_load(default_config_path().read_text())
    config['model']['hidden_layers'] = [32, 32]
    config['training']['max_epochs'] = 20
    config['virtual']['count'] = 12
    config_path = tmp_path / 'policy.yaml'
    config_path.write_text(yaml.safe_dump(config))
    checkpoint = tmp_path / 'out' / 'policy.safetensors'
    report = tmp_path / 'report.json'
    code = train.main(['--dataset', str(dataset), '--offline-bag', str(bag_path),
                       '--output', str(checkpoint), '--config', str(config_path),
                       '--report', str(report), '--quiet'])
    out = capsys.readouterr().out
    assert code == 0, out
    assert '12 virtual demonstrations from' in out
    # 6 human demonstrations: 1 held out, 5 + 12 virtual trained on.
    assert 'training on 17 demonstrations, validating on 1' in out
    policy = Policy.load(checkpoint)
    assert policy.config.model.hidden_layers == (32, 32)
    assert policy.summary['train_demonstrations'] == 17
    assert len(policy.summary['virtual_fit_degrees']) == 12
    assert json.loads(report.read_text())['validation'][0]['rmse_mm'] > 0.0

    metrics_path = tmp_path / 'metrics.json'
    assert evaluate.main(['--policy', str(checkpoint), '--dataset', str(held_out),
                          '--json', str(metrics_path)]) == 0
    table = capsys.readouterr().out
    assert all(d.name in table for d in demonstrations[6:])
    result = json.loads(metrics_path.read_text())
    assert len(result['demonstrations']) == 3
    assert set(result['mean']) == set(evaluate.METRICS)


def test_cli_errors_are_one_line(tmp_path, capsys):
    assert train.main(['--dataset', str(tmp_path), '--output', str(tmp_path / 'p')]) == 2
    error = capsys.readouterr().err
    assert error.startswith('error: ') and 'index.json' in error and error.count('\n') == 1
    assert evaluate.main(['--policy', str(tmp_path / 'none.safetensors'),
                          '--dataset', str(tmp_path)]) == 2
    assert 'none.safetensors: policy checkpoint does not exist' in capsys.readouterr().err
