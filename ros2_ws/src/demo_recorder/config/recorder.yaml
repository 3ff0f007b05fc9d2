# Generated from ros2_ws/src/demo_recorder/parameters/recorder.yaml
# by `python -m belt_common.parameter_schema --write`: do not edit.
# The defaults of node `recorder`, for `--ros-args --params-file FILE`;
# every parameter's type, range and description: docs/PARAMETERS.md.
recorder:
  ros__parameters:
    topics:
      - /joint_states
      - /force_torque_sensor_broadcaster/wrench
      - /hybrid_controller/tool_pose
      - /planner/path
      - /planner/trajectory
      - /hybrid_controller/correction
      - /human/wrench
      - /clock
    output_dir: demos
    flush_period: 0.5
    queue_depth: 5000
    max_queued: 100000
    match_timeout: 2.0
    episode:
      path_id: ''
      operator: ''
      seed: -1
      outcome: ''
      notes: ''
