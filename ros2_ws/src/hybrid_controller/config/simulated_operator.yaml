# Generated from ros2_ws/src/hybrid_controller/parameters/simulated_operator.yaml
# by `python -m belt_common.parameter_schema --write`: do not edit.
# The defaults of node `simulated_operator`, for `--ros-args --params-file FILE`;
# every parameter's type, range and description: docs/PARAMETERS.md.
simulated_operator:
  ros__parameters:
    stiffness: 400.0
    integral_gain: 1500.0
    damping: 30.0
    reaction_delay: 0.15
    force_limit: 30.0
    noise_std: 0.5
    engage_height: 0.06
    full_height: 0.02
    integral_limit: 20.0
    ease_from: 28.0
    ease_gain: 0.0003
    lookahead: 0.012
    rate_hz: 100.0
    seed: 0
    stale_after: 0.1
    intention: correcting
    topics:
      reference: /planner/path
    enabled: true
