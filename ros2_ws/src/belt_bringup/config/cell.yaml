# The simulated cell: every node of the graph with the parameters it runs with here, on top of
# its package's defaults (config/<node>.yaml of each package). A standard ROS 2 parameter file:
# `bringup` passes it to every node with --params-file, and so does launch/cell.launch.py;
# the experiment (belt_experiment) runs on this graph. Seconds are sim time unless noted.
sim:
  ros__parameters:
    time_mode: fast
    # One cell, one belt (identified once): the instances differ in where the target pulley
    # really sits (a 2 mm disc round its modelled place) and in the belt within its
    # tolerance, not by the +-1 % length and +-20 % stiffness of arbitrary belts.
    target_offset_radius: 0.002
    rest_length_spread: 0.003
    stiffness_spread: 0.05
    damping_spread: 0.1
    friction_spread: 0.1
    # Two cells on two cores: a controller or operator may wait for the CPU far longer than
    # the default 50 ms, and a step taken without its command or push would make the
    # episode depend on the load. Nor is 2 s enough: a command or push lost on its way
    # (all are reliable) is sent again on its publisher's heartbeat, every 3 s by Fast
    # DDS's default, and the ones after it wait for it (CI: one push missed in an episode,
    # under load). A dead node is seen by the graph's watch instead.
    lockstep_timeout: 10.0
hybrid_controller:
  ros__parameters:
    use_sim_time: true
    topics:
      reference: /experiment/reference
      reference_type: path
      # The admittance yields to the person's push as the sim's guidance handle reads it;
      # the wrist reads the belt too (its pull, tens of newtons, would drag a compliant tool
      # by centimetres).
      guidance: /handle/wrench
    admittance:
      # Softer than the default 500 N/m: the person guides the tool along centimetres of
      # swing round the pulley (tuned with the operator below: 0.9 mm RMS off the intended
      # path against 1.8 mm, operator_model with a unit admittance).
      stiffness: [200.0, 200.0, 200.0]
      damping: [200.0, 200.0, 200.0]
    safety:
      # Round the pulley the belt's pull at the gripper reaches about 150 N while its mean
      # tension stays below 30 N (friction holds the belt on the flange): above the default
      # 80 N. Beyond 300 N (the simulated belt caught on itself or a flange) the arm holds,
      # as a real one would stop; the evaluator judges the tension separately.
      wrench_limit: [300.0, 300.0, 300.0, 50.0, 50.0, 50.0]
simulated_operator:
  ros__parameters:
    use_sim_time: true
    intention: correcting
    topics:
      reference: /experiment/reference
    # A firm hand: with the handle the belt does not pull against the person, so a small
    # integral suffices (the default 1500 N/(m s) overshot downward by 3 mm).
    stiffness: 1000.0
    integral_gain: 500.0
    integral_limit: 10.0
recorder:
  ros__parameters:
    use_sim_time: true
    topics: [/joint_states, /force_torque_sensor_broadcaster/wrench,
             /hybrid_controller/tool_pose, /hybrid_controller/correction,
             /experiment/reference, /human/wrench, /simulated_operator/intended_correction,
             /sim/belt_state, /sim/target_pulley, /clock]
planner:
  ros__parameters: {}
policy_server:
  ros__parameters: {}
