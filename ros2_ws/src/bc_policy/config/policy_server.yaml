# Generated from ros2_ws/src/bc_policy/parameters/policy_server.yaml
# by `python -m belt_common.parameter_schema --write`: do not edit.
# The defaults of node `policy_server`, for `--ros-args --params-file FILE`;
# every parameter's type, range and description: docs/PARAMETERS.md.
policy_server:
  ros__parameters:
    policy_path: ''
    verify:
      clearance: 0.0
      max_tilt: 0.1745
