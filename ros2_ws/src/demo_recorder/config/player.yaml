# Generated from ros2_ws/src/demo_recorder/parameters/player.yaml
# by `python -m belt_common.parameter_schema --write`: do not edit.
# The defaults of node `player`, for `--ros-args --params-file FILE`;
# every parameter's type, range and description: docs/PARAMETERS.md.
player:
  ros__parameters:
    bag: ''
    rate: 1.0
    loop: false
    start_offset: 0.0
    topics: []
    clock_hz: 0.0
    wait_for_subscribers: 0.0
