# Node `sim`'s parameters, declared once (generate_parameter_library's layout,
# read by belt_common.parameter_schema). config/sim.yaml and docs/PARAMETERS.md
# are generated from it: `python -m belt_common.parameter_schema --write`.
sim:
  rate_hz:
    type: double
    default_value: 500.0
    description: physics and state rate (Hz); the UR10e RTDE rate is 500
    read_only: true
    validation:
      bounds<>: [100.0, 2000.0]
  gui:
    type: bool
    default_value: false
    description: open the PyBullet GUI (needs a display)
    read_only: true
  time_mode:
    type: string
    default_value: real_time
    description: '''real_time'' (paced to the wall clock) or ''fast'' (as fast as possible,
      in lockstep with the controller)'
    read_only: true
    validation:
      one_of<>: [[real_time, fast]]
      not_empty<>: []
  with_belt:
    type: bool
    default_value: true
    description: 'simulate the belt (false: the arm and board only)'
    read_only: true
  seed:
    type: int
    default_value: -1
    description: 'truth seed used by ~/reset; -1: the nominal world'
    validation:
      bounds<>: [-1, 2147483647]
  target_offset_radius:
    type: double
    default_value: 0.002
    description: target pulley offset, radius of the disc (m); applied at the next ~/reset
      with seed >= 0
    validation:
      bounds<>: [0.0, 0.01]
  target_offset_bias_x:
    type: double
    default_value: 0.0
    description: systematic target pulley offset along board x (m), added to the random
      disc; applied at the next ~/reset with seed >= 0
    validation:
      bounds<>: [-0.01, 0.01]
  target_offset_bias_y:
    type: double
    default_value: 0.0
    description: the same along board y (m); applied at the next ~/reset with seed >=
      0
    validation:
      bounds<>: [-0.01, 0.01]
  rest_length_spread:
    type: double
    default_value: 0.01
    description: belt rest length spread, relative +-; applied at the next ~/reset with
      seed >= 0
    validation:
      bounds<>: [0.0, 0.05]
  stiffness_spread:
    type: double
    default_value: 0.2
    description: belt stiffness spread, relative +-; applied at the next ~/reset with
      seed >= 0
    validation:
      bounds<>: [0.0, 0.5]
  damping_spread:
    type: double
    default_value: 0.3
    description: belt damping spread, relative +-; applied at the next ~/reset with seed
      >= 0
    validation:
      bounds<>: [0.0, 0.9]
  friction_spread:
    type: double
    default_value: 0.2
    description: belt friction spread, absolute +-; applied at the next ~/reset with seed
      >= 0
    validation:
      bounds<>: [0.0, 0.5]
  tension_limit:
    type: double
    default_value: 40.0
    description: belt tension the episode must stay below to succeed (N)
    validation:
      bounds<>: [1.0, 500.0]
  human_wrench_timeout:
    type: double
    default_value: 0.1
    description: stop applying /human/wrench this long (sim s) after the last one
    validation:
      bounds<>: [0.002, 10.0]
  lockstep_timeout:
    type: double
    default_value: 0.05
    description: 'fast mode: wall seconds to wait for a command (and a person''s push,
      once pushes come) after each state'
    validation:
      bounds<>: [0.0001, 10.0]
  human_delay:
    type: double
    default_value: 0.03
    description: 'sim s from a /human/wrench stamp to the step it is applied at (fast
      mode: the sim waits for the push that is due); at least what the pusher takes: the
      operator''s 10 ms tick, 10 ms lag and a step'
    validation:
      bounds<>: [0.0, 1.0]
  schedule:
    release_at:
      type: double
      default_value: -1.0
      description: 'sim s at which the gripper lets go of the belt (a time at or before
        the last ~/reset: none)'
      validation:
        bounds<>: [-1.0, 1000000000.0]
    hold_at:
      type: double
      default_value: -1.0
      description: 'sim s at which the sim stops stepping until the next ~/reset, so ~/evaluate
        sees that instant (a time at or before the last ~/reset: none)'
      validation:
        bounds<>: [-1.0, 1000000000.0]
  hold_until_reset:
    type: bool
    default_value: false
    description: 'take no step before the first ~/reset (holding at sim time 0, said on
      /sim/held): a client that resets before every episode gets no steps that nobody
      uses'
    read_only: true
  recorder_progress_topic:
    type: string
    default_value: /recorder/progress
    description: 'fast mode: a recorder''s progress (rosgraph_msgs/Clock, the newest sim
      time it has taken) to wait for; '''' waits for none'
    read_only: true
  recorder_window:
    type: double
    default_value: 0.5
    description: 'fast mode: sim seconds a recorder may lag before the sim waits for it
      (then until it is within half of that)'
    read_only: true
    validation:
      bounds<>: [0.01, 10.0]
  recorder_timeout:
    type: double
    default_value: 2.0
    description: 'fast mode: wall seconds without a progress report after which a recorder
      is no longer waited for (it died)'
    read_only: true
    validation:
      bounds<>: [0.1, 60.0]
  force_noise:
    type: double
    default_value: 2.0
    description: wrist sensor force noise, standard deviation (N; the UR10e's force precision
      is about 5 N)
    read_only: true
    validation:
      bounds<>: [0.0, 50.0]
  torque_noise:
    type: double
    default_value: 0.1
    description: wrist sensor torque noise, standard deviation (N m; the UR10e's torque
      precision is about 0.2 N m)
    read_only: true
    validation:
      bounds<>: [0.0, 5.0]
  marker_rate_hz:
    type: double
    default_value: 20.0
    description: rate of /sim/belt_markers (sim Hz)
    validation:
      bounds<>: [0.1, 500.0]
