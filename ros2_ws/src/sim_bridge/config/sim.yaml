# Generated from ros2_ws/src/sim_bridge/parameters/sim.yaml
# by `python -m belt_common.parameter_schema --write`: do not edit.
# The defaults of node `sim`, for `--ros-args --params-file FILE`;
# every parameter's type, range and description: docs/PARAMETERS.md.
sim:
  ros__parameters:
    rate_hz: 500.0
    gui: false
    time_mode: real_time
    with_belt: true
    seed: -1
    target_offset_radius: 0.002
    target_offset_bias_x: 0.0
    target_offset_bias_y: 0.0
    rest_length_spread: 0.01
    stiffness_spread: 0.2
    damping_spread: 0.3
    friction_spread: 0.2
    tension_limit: 40.0
    human_wrench_timeout: 0.1
    lockstep_timeout: 0.05
    human_delay: 0.03
    schedule:
      release_at: -1.0
      hold_at: -1.0
    hold_until_reset: false
    recorder_progress_topic: /recorder/progress
    recorder_window: 0.5
    recorder_timeout: 2.0
    force_noise: 2.0
    torque_noise: 0.1
    marker_rate_hz: 20.0
