# Node `hybrid_controller`: a standard ROS 2 parameter file. Every entry is a parameter of
# the node with its dotted name (`loop.rate_hz`), declared with the range and description
# in hybrid_controller/controller_config.py. These are the defaults;
# `--ros-args --params-file FILE` and `-p topics.reference:=/policy_server/trajectory`
# override them.
hybrid_controller:
  ros__parameters:
    loop:
      rate_hz: 500.0                 # the UR e-Series real-time interface rate
      # Real-time settings (docs/HYBRID_CONTROLLER.md, "Real-time settings"); each one warns and
      # is skipped where the system refuses it. bench/controller.py runs with 80, 1 and 0.
      realtime_priority: 0           # SCHED_FIFO priority of the loop thread (the node's other
                                     # threads just below it), 0 = normal scheduling
      cpu: -1                        # the loop thread's CPU (the node's other threads kept off
                                     # it), -1 = any; best an isolated one (isolcpus=)
      cpu_dma_latency_us: -1         # keeps every CPU out of idle states slower to leave than this
                                     # while the node runs (/dev/cpu_dma_latency), -1 = no request
      state_divider: 1               # tool pose and correction every Nth cycle (1: 500 Hz)
      auto_start: true               # follow each new reference as it arrives
      require_wrench: true           # hold while the wrist wrench is missing or stale
      tare_on_start: true            # take the wrench bias when a reference starts
    topics:
      reference: /planner/trajectory    # what to follow; /policy_server/trajectory for the policy
      reference_type: trajectory        # trajectory (JointTrajectory) or path (nav_msgs/Path,
                                        # poses stamped at their times)
      wrench: /force_torque_sensor_broadcaster/wrench
      guidance: none                    # a hand-guiding handle's own force sensor (WrenchStamped,
                                        # base_link or tool0 frame): the admittance then acts on the
                                        # person's push alone, the wrist still on force axes and safety
    task:                            # task frame = base frame; per axis x, y, z
      selection: [1, 1, 1]           # 1 position-controlled (with admittance), 0 force-controlled
      force_setpoint: [0.0, 0.0, 0.0]  # N, on the force axes
    admittance:                      # M x_dd + D x_d + K x = F_ext on the position axes
      mass: [10.0, 10.0, 10.0]       # kg
      damping: [300.0, 300.0, 300.0]  # N s/m
      stiffness: [500.0, 500.0, 500.0]  # N/m; 0 lets a person move the tool freely
      max_offset: 0.10               # m
    force:                           # PI regulation on the force axes. The arm is about
      kp: [0.0001, 0.0001, 0.0001]   # 1e5 N/m stiff at the tool, so kp x 1e5 = 10 1/s stays well
      ki: [0.001, 0.001, 0.001]      # below the servo's and the wrench filter's bandwidth
                                     # (m/s per N, m/s per N s)
      integral_limit: 0.5            # N s: ki x 0.5 N s = 0.5 mm/s of approach from the integral
    motion:
      position_gain: 250.0           # 1/s
      orientation_gain: 50.0         # 1/s
      max_linear_speed: 0.25         # m/s
      max_angular_speed: 1.0         # rad/s
      ik_damping: 0.01
    sensor:
      cutoff_hz: 20.0                # first-order low-pass of the wrist wrench
      payload_mass: 0.5              # kg below the sensor (the gripper)
      payload_com: [0.0, 0.0, 0.07]  # m, tool0 frame
    safety:
      joint_state_timeout: 0.010     # s
      wrench_timeout: 0.010          # s
      wrench_limit: [80.0, 80.0, 80.0, 8.0, 8.0, 8.0]  # N, N m
      max_reference_jump: 0.010      # m
