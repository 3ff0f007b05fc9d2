# Generated from ros2_ws/src/hybrid_controller/parameters/teleop.yaml
# by `python -m belt_common.parameter_schema --write`: do not edit.
# The defaults of node `teleop`, for `--ros-args --params-file FILE`;
# every parameter's type, range and description: docs/PARAMETERS.md.
teleop:
  ros__parameters:
    force: 10.0
    hold: 0.4
