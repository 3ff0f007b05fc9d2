# Generated from ros2_ws/src/belt_planner/parameters/planner.yaml
# by `python -m belt_common.parameter_schema --write`: do not edit.
# The defaults of node `planner`, for `--ros-args --params-file FILE`;
# every parameter's type, range and description: docs/PARAMETERS.md.
planner:
  ros__parameters:
    path:
      timesteps: 50
      nominal_duration: 8.0
      velocity_scale: 0.3
      length_weight: 10000.0
    force:
      lower: 1.0
      upper: 35.0
    hunt_crossley:
      k: 1500.0
      beta: 1.0
      lam: 0.0
    collision:
      d_safe: 0.003
      d_check: 0.03
    orientation:
      max_tilt: 0.1745
    tolerances:
      waypoint: 0.002
      goal: 0.001
      force: 0.2
      collision: 0.0005
      tilt: 0.005
    solver:
      trust_box: 0.1
      min_trust_box: 0.0001
      improve_ratio: 0.25
      trust_shrink: 0.1
      trust_expand: 1.5
      initial_penalty: 10.0
      penalty_scale: 10.0
      max_penalty_increases: 5
      max_iterations: 50
      min_approx_improve: 0.0001
    waypoints:
      angle_tolerance: 0.1
      radius_tolerance: 0.001
      height_tolerance: 0.001
    batch:
      count: 100
      seed: 0
      workers: 2
      output_dir: offline_paths
      start: current
