"""Node parameter schemas (pure): reading, validation, the params object, the generated
defaults file and reference."""

import pickle
import re

import pytest
import yaml

from belt_common.parameter_schema import (
    load_params,
    load_schema,
    read_parameter_file,
    reference_text,
)
from belt_description.config import ConfigError

SCHEMA = """\
demo:
  rate_hz:
    type: double
    default_value: 500.0
    description: loop rate (Hz)
    read_only: true
    validation:
      bounds<>: [50.0, 1000.0]
  mode:
    type: string
    default_value: fast
    description: how to run
    validation:
      one_of<>: [[fast, real_time]]
  gains:
    kp:
      type: double_array
      default_value: [1.0, 2.0, 3.0]
      description: per axis
      validation:
        element_bounds<>: [0.0, 10.0]
        fixed_size<>: [3]
    count:
      type: int
      default_value: 4
      description: how many
      validation:
        bounds<>: [1, 9]
  note:
    type: string
    default_value: ''
    description: may be empty
  topics:
    type: string_array
    default_value: []
    description: names
"""


@pytest.fixture
def schema(tmp_path):
    path = tmp_path / 'demo.yaml'
    path.write_text(SCHEMA)
    return load_schema(path, 'demo_package')


def test_a_schema_reads_into_specs_by_dotted_name(schema):
    assert list(schema.parameters) == ['rate_hz', 'mode', 'gains.kp', 'gains.count', 'note',
                                       'topics']
    kp = schema.parameters['gains.kp']
    assert (kp.type, kp.default, kp.bounds, kp.fixed_size) == ('double_array',
                                                               (1.0, 2.0, 3.0), (0.0, 10.0), 3)
    assert schema.parameters['rate_hz'].read_only
    assert schema.parameters['mode'].one_of == ('fast', 'real_time')


def test_params_are_nested_frozen_attributes_validated_on_replace(schema):
    params = schema.params()
    assert params.rate_hz == 500.0 and params.gains.kp == (1.0, 2.0, 3.0)
    assert params.gains.flat() == {'kp': (1.0, 2.0, 3.0), 'count': 4}
    with pytest.raises(AttributeError, match='frozen'):
        params.gains.count = 5
    changed = params.replace({'gains.count': 9, 'mode': 'real_time'})
    assert (changed.gains.count, changed.mode, params.gains.count) == (9, 'real_time', 4)
    assert pickle.loads(pickle.dumps(changed)) == changed != params


@pytest.mark.parametrize('name, value, problem', [
    ('rate_hz', 20.0, 'rate_hz: must be >= 50.0, got 20.0'),
    ('rate_hz', 'fast', "rate_hz: must be a number, got 'fast'"),
    ('mode', 'slow', "mode: unknown value 'slow'; expected one of ['fast', 'real_time']"),
    ('gains.kp', [1.0, 2.0], 'gains.kp: must be a list of 3 values'),
    ('gains.kp', [1.0, 2.0, 11.0], 'gains.kp[2]: must be <= 10.0, got 11.0'),
    ('gains.count', 2.5, 'gains.count: must be an integer, got 2.5'),
    ('topics', ['/a', ''], "topics[1]: must be a non-empty string, got ''"),
    ('gains.kd', 1.0, "gains.kd: is not a parameter of demo (closest: 'gains.kp')"),
])
def test_a_bad_value_is_refused_naming_the_parameter(schema, name, value, problem):
    with pytest.raises(ConfigError, match=re.escape(f'test: {problem}')):
        schema.params({name: value}, 'test')


def test_a_bad_schema_is_refused(tmp_path):
    path = tmp_path / 'bad.yaml'
    path.write_text('demo:\n  x:\n    type: float\n    default_value: 1.0\n'
                    '    description: d\n')
    with pytest.raises(ConfigError, match="demo.x.type: unknown value 'float'"):
        load_schema(path, 'p')
    path.write_text('demo:\n  x:\n    type: int\n    default_value: 20\n    description: d\n'
                    '    validation:\n      bounds<>: [0, 10]\n')
    with pytest.raises(ConfigError, match='default_value: must be <= 10, got 20'):
        load_schema(path, 'p')
    path.write_text('demo:\n  x:\n    type: int\n    default_value: 2\n    description: d\n'
                    '    validation:\n      lower_bounds<>: [0]\n')
    with pytest.raises(ConfigError, match='lower_bounds<>: unknown validation'):
        load_schema(path, 'p')


def test_the_defaults_file_is_a_ros_parameter_file_of_the_defaults(schema, tmp_path):
    text = schema.defaults_file_text()
    assert text.startswith('# Generated from ros2_ws/src/demo_package/parameters/demo.yaml\n')
    path = tmp_path / 'demo_defaults.yaml'
    path.write_text(text)
    assert read_parameter_file(path, 'demo') == {
        'rate_hz': 500.0, 'mode': 'fast', 'gains.kp': [1.0, 2.0, 3.0], 'gains.count': 4,
        'note': '', 'topics': []}
    assert yaml.safe_load(text)['demo']['ros__parameters']['gains'] == {
        'kp': [1.0, 2.0, 3.0], 'count': 4}


def test_the_reference_has_a_row_per_parameter(schema):
    text = reference_text([schema])
    assert '## `demo` (demo_package)' in text
    assert '| `gains.kp` | double_array | `[1.0, 2.0, 3.0]` | 0.0 to 10.0 each; 3 values | no ' \
           '| per axis |' in text
    assert "| `mode` | string | `fast` | one of `fast`, `real_time` | no | how to run |" in text


def test_loading_without_a_node_takes_a_file_then_overrides(tmp_path):
    path = tmp_path / 'planner.yaml'
    path.write_text('planner:\n  ros__parameters:\n    use_sim_time: true\n'
                    '    force: {upper: 30.0}\n')
    params = load_params('belt_planner', 'planner', {'force.lower': 2.0}, path)
    assert (params.force.lower, params.force.upper, params.path.timesteps) == (2.0, 30.0, 50)
    path.write_text('planner:\n  ros__parameters:\n    force: {uper: 30.0}\n')
    with pytest.raises(ConfigError, match="force.uper: is not a parameter of planner "
                                          r"\(closest: 'force.upper'\)"):
        load_params('belt_planner', 'planner', path=path)
