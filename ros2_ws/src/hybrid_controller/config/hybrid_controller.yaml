# Generated from ros2_ws/src/hybrid_controller/parameters/hybrid_controller.yaml
# by `python -m belt_common.parameter_schema --write`: do not edit.
# The defaults of node `hybrid_controller`, for `--ros-args --params-file FILE`;
# every parameter's type, range and description: docs/PARAMETERS.md.
hybrid_controller:
  ros__parameters:
    loop:
      rate_hz: 500.0
      realtime_priority: 0
      cpu: -1
      cpu_dma_latency_us: -1
      state_divider: 1
      auto_start: true
      require_wrench: true
      tare_on_start: true
    topics:
      reference: /planner/trajectory
      reference_type: trajectory
      wrench: /force_torque_sensor_broadcaster/wrench
      guidance: none
    task:
      selection: [1, 1, 1]
      force_setpoint: [0.0, 0.0, 0.0]
    admittance:
      mass: [10.0, 10.0, 10.0]
      damping: [300.0, 300.0, 300.0]
      stiffness: [500.0, 500.0, 500.0]
      max_offset: 0.1
    force:
      kp: [0.0001, 0.0001, 0.0001]
      ki: [0.001, 0.001, 0.001]
      integral_limit: 0.5
    motion:
      position_gain: 250.0
      orientation_gain: 50.0
      max_linear_speed: 0.25
      max_angular_speed: 1.0
      ik_damping: 0.01
    sensor:
      cutoff_hz: 20.0
      payload_mass: 0.5
      payload_com: [0.0, 0.0, 0.07]
    safety:
      joint_state_timeout: 0.01
      wrench_timeout: 0.01
      wrench_limit: [80.0, 80.0, 80.0, 8.0, 8.0, 8.0]
      max_reference_jump: 0.01
