# Node `teleop`'s parameters, declared once (generate_parameter_library's layout,
# read by belt_common.parameter_schema). config/teleop.yaml and docs/PARAMETERS.md
# are generated from it: `python -m belt_common.parameter_schema --write`.
teleop:
  force:
    type: double
    default_value: 10.0
    description: N per key press (+/- change it by 2 N)
    validation:
      bounds<>: [0.0, 30.0]
  hold:
    type: double
    default_value: 0.4
    description: s a key press keeps pushing
    validation:
      bounds<>: [0.05, 5.0]
