"""Hunt-Crossley identification: recovers known parameters, refuses degenerate data."""

import subprocess

import numpy as np
import pytest
import yaml

from belt_common.parameter_schema import read_parameter_file
from belt_common.process_graph import executable_path
from belt_planner.belt_model import HuntCrossley
from belt_planner.identification import IdentificationError, fit_hunt_crossley
from belt_planner.planner_config import load_planner_params

TRUE = HuntCrossley(k=1500.0, beta=1.15, lam=900.0)


def synthetic(n=800, noise=0.01, seed=0):
    rng = np.random.default_rng(seed)
    d = rng.uniform(-0.003, 0.02, n)        # some samples slack, which the fit must skip
    rate = rng.uniform(-0.1, 0.1, n)
    force = TRUE.force(d, rate) * (1.0 + noise * rng.standard_normal(n))
    return d, rate, force


def test_recovers_known_parameters_from_noisy_data_within_3_percent():
    result = fit_hunt_crossley(*synthetic())
    for name in ('k', 'beta', 'lam'):
        assert getattr(result.model, name) == pytest.approx(getattr(TRUE, name), rel=0.03), name
        # The reported standard error is consistent with the actual error.
        assert abs(getattr(result.model, name) - getattr(TRUE, name)) < 5 * \
            result.standard_errors[name]
    assert result.r_squared > 0.99
    assert result.samples_used < result.samples_total  # slack samples left out
    assert 0.0 < result.rmse < 0.3


@pytest.mark.parametrize('change, words', [
    (lambda d, r, f: (-np.abs(d), r, f), 'none of the'),
    (lambda d, r, f: (d[:12], r[:12], f[:12]), 'only'),
    (lambda d, r, f: (np.where(np.arange(len(d)) == 5, np.nan, d), r, f), 'NaN'),
    (lambda d, r, f: (d, r[:-1], f), 'differ in length'),
    (lambda d, r, f: (np.full_like(d, 0.01), r, f), 'same elongation'),
])
def test_refuses_degenerate_samples(change, words):
    with pytest.raises(IdentificationError, match=words):
        fit_hunt_crossley(*change(*synthetic(n=100)))


def test_identify_cli_reads_a_csv_and_writes_a_planner_parameter_file(tmp_path):
    d, rate, force = synthetic(seed=1)
    csv = tmp_path / 'pull.csv'
    rows = '\n'.join(f'{i * 0.002},{a},{b},{c}' for i, (a, b, c) in enumerate(zip(d, rate, force)))
    csv.write_text('time_s,elongation_m,elongation_rate_mps,tension_n\n' + rows + '\n')
    output = tmp_path / 'hc.yaml'
    run = subprocess.run([str(executable_path('belt_planner', 'identify')), str(csv),
                          '--output', str(output)], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    fitted = yaml.safe_load(output.read_text())['planner']['ros__parameters']['hunt_crossley']
    assert fitted['k'] == pytest.approx(TRUE.k, rel=0.03)
    assert fitted['beta'] == pytest.approx(TRUE.beta, rel=0.03)
    # The file is one the planner reads as its parameters, after its defaults.
    config = load_planner_params(overrides={
        name: value for name, value in read_parameter_file(output, 'planner').items()})
    assert config.hunt_crossley.k == pytest.approx(fitted['k'])

    broken = tmp_path / 'broken.csv'
    broken.write_text('time_s,elongation_m\n0,0.1\n')
    run = subprocess.run([str(executable_path('belt_planner', 'identify')), str(broken)],
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 2 and 'missing columns' in run.stderr
    assert 'Traceback' not in run.stderr


def test_identify_cli_reads_belt_state_from_a_bag(tmp_path):
    from geometry_msgs.msg import Vector3Stamped

    from belt_common.bags import BagWriter, serialize_cdr
    d, rate, force = synthetic(seed=2)
    with BagWriter(tmp_path / 'pull') as bag:
        bag.add_topic('/sim/belt_state', 'geometry_msgs/msg/Vector3Stamped')
        for i, sample in enumerate(zip(d, rate, force)):
            message = Vector3Stamped()
            message.vector.x, message.vector.y, message.vector.z = map(float, sample)
            bag.write('/sim/belt_state', i * 2_000_000, serialize_cdr(message))
    run = subprocess.run([str(executable_path('belt_planner', 'identify')), str(tmp_path / 'pull')],
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    assert '"samples_total": 800' in run.stdout
    run = subprocess.run([str(executable_path('belt_planner', 'identify')), str(tmp_path / 'pull'),
                          '--topic', '/nothing'], capture_output=True, text=True, timeout=60)
    assert run.returncode == 2 and 'no topic /nothing' in run.stderr
