# Node `hybrid_controller`'s parameters, declared once (generate_parameter_library's layout,
# read by belt_common.parameter_schema). config/hybrid_controller.yaml and docs/PARAMETERS.md
# are generated from it: `python -m belt_common.parameter_schema --write`.
hybrid_controller:
  loop:
    rate_hz:
      type: double
      default_value: 500.0
      description: 'control loop rate (Hz); 500: the UR e-Series real-time interface rate'
      read_only: true
      validation:
        bounds<>: [50.0, 1000.0]
    realtime_priority:
      type: int
      default_value: 0
      description: 'SCHED_FIFO priority of the loop thread, the node''s other threads
        just below (0: normal scheduling; docs/HYBRID_CONTROLLER.md, "Real-time settings";
        warns and is skipped where the system refuses it; bench/controller.py runs with
        80)'
      read_only: true
      validation:
        bounds<>: [0, 98]
    cpu:
      type: int
      default_value: -1
      description: 'CPU the loop thread runs on, the node''s other threads kept off it
        (-1: any; best an isolated one, isolcpus=)'
      read_only: true
      validation:
        bounds<>: [-1, 1023]
    cpu_dma_latency_us:
      type: int
      default_value: -1
      description: 'wake-up latency (us) requested of every CPU while the node runs, through
        /dev/cpu_dma_latency: keeps every CPU out of idle states slower to leave (-1:
        no request)'
      read_only: true
      validation:
        bounds<>: [-1, 100000]
    state_divider:
      type: int
      default_value: 1
      description: publish tool pose and correction every Nth cycle
      validation:
        bounds<>: [1, 100]
    auto_start:
      type: bool
      default_value: true
      description: follow each new reference on arrival
    require_wrench:
      type: bool
      default_value: true
      description: hold while the wrench is stale
    tare_on_start:
      type: bool
      default_value: true
      description: take the wrench bias at each start
  topics:
    reference:
      type: string
      default_value: /planner/trajectory
      description: 'reference topic: what to follow (/policy_server/trajectory for the
        policy)'
      read_only: true
      validation:
        not_empty<>: []
    reference_type:
      type: string
      default_value: trajectory
      description: trajectory (JointTrajectory) or path (nav_msgs/Path)
      read_only: true
      validation:
        one_of<>: [[trajectory, path]]
        not_empty<>: []
    wrench:
      type: string
      default_value: /force_torque_sensor_broadcaster/wrench
      description: wrist WrenchStamped topic
      read_only: true
      validation:
        not_empty<>: []
    guidance:
      type: string
      default_value: none
      description: 'guidance handle WrenchStamped topic (base_link or tool0 frame) the
        admittance acts on, so it acts on the person''s push alone while the wrist wrench
        still serves the force axes and safety (''none'': the wrist wrench)'
      read_only: true
      validation:
        not_empty<>: []
  task:
    selection:
      type: int_array
      default_value: [1, 1, 1]
      description: 1 = position axis (with admittance), 0 = force axis (x, y, z of the
        task frame, which is the base frame)
      validation:
        element_bounds<>: [0, 1]
        fixed_size<>: [3]
    force_setpoint:
      type: double_array
      default_value: [0.0, 0.0, 0.0]
      description: N on the force axes
      validation:
        element_bounds<>: [-200.0, 200.0]
        fixed_size<>: [3]
  admittance:
    mass:
      type: double_array
      default_value: [10.0, 10.0, 10.0]
      description: 'admittance mass per axis (kg): M x_dd + D x_d + K x = F_ext on the
        position axes'
      validation:
        element_bounds<>: [0.01, 1000.0]
        fixed_size<>: [3]
    damping:
      type: double_array
      default_value: [300.0, 300.0, 300.0]
      description: admittance damping per axis (N s/m)
      validation:
        element_bounds<>: [0.01, 100000.0]
        fixed_size<>: [3]
    stiffness:
      type: double_array
      default_value: [500.0, 500.0, 500.0]
      description: 'admittance stiffness per axis (N/m; 0: a person moves the tool freely)'
      validation:
        element_bounds<>: [0.0, 1000000.0]
        fixed_size<>: [3]
    max_offset:
      type: double
      default_value: 0.1
      description: largest compliant offset from the reference (m)
      validation:
        bounds<>: [0.0001, 0.5]
  force:
    kp:
      type: double_array
      default_value: [0.0001, 0.0001, 0.0001]
      description: force regulation, proportional (m/s per N); the arm is about 1e5 N/m
        stiff at the tool, so kp x 1e5 = 10 1/s stays well below the servo's and the wrench
        filter's bandwidth
      validation:
        element_bounds<>: [0.0, 1.0]
        fixed_size<>: [3]
    ki:
      type: double_array
      default_value: [0.001, 0.001, 0.001]
      description: force regulation, integral (m/s per N s)
      validation:
        element_bounds<>: [0.0, 10.0]
        fixed_size<>: [3]
    integral_limit:
      type: double
      default_value: 0.5
      description: 'clamp of the force integral (N s): ki x 0.5 N s = 0.5 mm/s of approach
        from the integral'
      validation:
        bounds<>: [0.001, 1000.0]
  motion:
    position_gain:
      type: double
      default_value: 250.0
      description: tool position tracking gain (1/s)
      validation:
        bounds<>: [0.1, 1000.0]
    orientation_gain:
      type: double
      default_value: 50.0
      description: tool orientation tracking gain (1/s)
      validation:
        bounds<>: [0.1, 1000.0]
    max_linear_speed:
      type: double
      default_value: 0.25
      description: largest tool speed (m/s)
      validation:
        bounds<>: [0.001, 2.0]
    max_angular_speed:
      type: double
      default_value: 1.0
      description: largest tool angular speed (rad/s)
      validation:
        bounds<>: [0.001, 6.0]
    ik_damping:
      type: double
      default_value: 0.01
      description: damped least-squares damping of the velocity IK
      validation:
        bounds<>: [1.0e-06, 1.0]
  sensor:
    cutoff_hz:
      type: double
      default_value: 20.0
      description: wrench first-order low-pass cutoff (Hz)
      validation:
        bounds<>: [0.1, 250.0]
    payload_mass:
      type: double
      default_value: 0.5
      description: kg below the sensor (the gripper)
      validation:
        bounds<>: [0.0, 20.0]
    payload_com:
      type: double_array
      default_value: [0.0, 0.0, 0.07]
      description: centre of mass of the payload below the sensor (m, sensor frame tool0)
      validation:
        element_bounds<>: [-0.5, 0.5]
        fixed_size<>: [3]
  safety:
    joint_state_timeout:
      type: double
      default_value: 0.01
      description: hold when the joint state is older (s)
      validation:
        bounds<>: [0.001, 1.0]
    wrench_timeout:
      type: double
      default_value: 0.01
      description: hold when the wrench is older (s)
      validation:
        bounds<>: [0.001, 1.0]
    wrench_limit:
      type: double_array
      default_value: [80.0, 80.0, 80.0, 8.0, 8.0, 8.0]
      description: hold beyond this wrist force and torque (N, N m)
      validation:
        element_bounds<>: [0.1, 1000.0]
        fixed_size<>: [6]
    max_reference_jump:
      type: double
      default_value: 0.01
      description: hold on a reference step larger than this in one cycle (m)
      validation:
        bounds<>: [0.0001, 1.0]
