# The end-to-end experiment (console script `experiment`, the README's main job) and the
# node graph it runs on (console script `bringup`, launch/experiment.launch.py). Every
# value is checked by sim_bridge/experiment_config.py. Seconds are sim time unless noted.
output_dir: out/experiment
seeds:
  identification: -1       # truth seed of the belt the pull test identifies (-1: the
                           # cell's belt as made; each instance's is within its tolerance)
  demonstrations: 1        # demonstration i runs on truth seed demonstrations + i
  held_out: 1001           # held-out instance i on truth seed held_out + i
  offline_paths: 0         # the planner batch's randomisation
  training: 0              # policy training and the pairing of virtual demonstrations
sizes:
  full:                    # the default run (the paper's sizes)
    offline_paths: 100
    demonstrations: 10     # offline paths 0..9, corrected by the simulated operator
    virtual_demonstrations: 100
    held_out: 10           # randomised task instances every condition is evaluated on
    max_epochs: 200
  quick:                   # what CI runs end to end
    offline_paths: 10
    demonstrations: 2
    virtual_demonstrations: 20
    held_out: 1
    max_epochs: 20
episode:
  settle_before_release: 1.0   # s after the reference ends, still holding the belt
  settle_after_release: 1.0    # s after letting go, before the sim evaluates the belt
  wall_timeout: 180.0          # s of wall time an episode may take before it is a failure
  service_timeout: 60.0        # s of wall time a service call may take (the batch: 20x)
# The graph: one process per node, with its parameters. `bringup` and the launch file
# start exactly these; the experiment adds the run's paths (output directories, the
# identified planner config, the trained policy).
graph:
  sim:
    package: sim_bridge
    parameters:
      time_mode: fast
      # One cell, one belt (identified once): the instances differ in where the target
      # pulley really sits (a 2 mm disc round its modelled place) and in the belt within
      # its tolerance, not by the +-1 % length and +-20 % stiffness of arbitrary belts.
      target_offset_radius: 0.002
      rest_length_spread: 0.003
      stiffness_spread: 0.05
      damping_spread: 0.1
      friction_spread: 0.1
  hybrid_controller:
    package: hybrid_controller
    parameters:
      use_sim_time: true
      topics.reference: /experiment/reference
      topics.reference_type: path
      # The admittance yields to the person's push as the sim's guidance handle reads it;
      # the wrist reads the belt too (its pull, tens of newtons, would drag a compliant
      # tool by centimetres).
      topics.guidance: /handle/wrench
      # A softer admittance than the default 500 N/m: the person guides the tool along
      # centimetres of swing round the pulley (tuned with the operator below: 0.9 mm RMS off
      # the intended path against 1.8 mm, operator_model with a unit admittance).
      admittance.stiffness: [200.0, 200.0, 200.0]
      admittance.damping: [200.0, 200.0, 200.0]
      # Round the pulley the belt's pull at the gripper reaches about 150 N while its mean
      # tension stays below 30 N (friction holds the belt on the flange): above the default
      # 80 N. Beyond 300 N (the simulated belt caught on itself or a flange) the arm holds,
      # as a real one would stop; the evaluator judges the tension separately.
      safety.wrench_limit: [300.0, 300.0, 300.0, 50.0, 50.0, 50.0]
  operator:
    package: hybrid_controller
    parameters:
      use_sim_time: true
      intention: seating
      reference_topic: /experiment/reference
      # A firm hand: with the handle the belt does not pull against the person, so a
      # small integral suffices (the default 1500 N/(m s) overshot downward by 3 mm).
      stiffness: 1000.0
      integral_gain: 500.0
      integral_limit: 10.0
  recorder:
    package: demo_recorder
    parameters:
      use_sim_time: true
      topics: [/joint_states, /force_torque_sensor_broadcaster/wrench,
               /hybrid_controller/tool_pose, /hybrid_controller/correction,
               /experiment/reference, /human/wrench, /operator/intended_correction,
               /sim/belt_state, /clock]
  planner:
    package: belt_planner
    parameters: {}
  policy_server:
    package: bc_policy
    parameters: {}
