# Node `sim` (the simulated cell): a standard ROS 2 parameter file. Every entry is a parameter
# of the node, declared with its range and description in sim_bridge/sim_config.py. These are
# the defaults; `--ros-args --params-file FILE` and `-p name:=value` override them.
sim:
  ros__parameters:
    rate_hz: 500.0              # physics and state rate; the UR10e's RTDE rate
    gui: false                  # the PyBullet GUI (needs a display)
    time_mode: real_time        # real_time (paced to the wall clock) or fast (lockstep)
    with_belt: true             # false: the arm and board only
    seed: -1                    # truth seed of ~/reset; -1: the nominal world
    # Truth randomisation (sim_bridge/truth.py), applied at the next ~/reset with seed >= 0.
    target_offset_radius: 0.002  # m, the target pulley's offset: radius of the disc
    target_offset_bias_x: 0.0    # m, board x: a systematic offset added to the disc
    target_offset_bias_y: 0.0    # m, board y
    rest_length_spread: 0.01     # relative +-, the belt's rest length
    stiffness_spread: 0.2        # relative +-
    damping_spread: 0.3          # relative +-
    friction_spread: 0.2         # absolute +-
    tension_limit: 40.0         # N: the episode succeeds only below it
    human_wrench_timeout: 0.1   # sim s: a /human/wrench older than this is let go
    lockstep_timeout: 0.05      # wall s the fast mode waits for a command after each state
    human_delay: 0.03           # sim s from a push's stamp to its step (>= what the pusher
                                # takes: the operator's 10 ms tick, 10 ms lag and a step)
    schedule:                   # episode events on sim time (-1, or before the reset: none)
      release_at: -1.0          # the gripper lets go of the belt
      hold_at: -1.0             # the sim stops stepping until the next reset
    hold_until_reset: false     # true: no step before the first reset (the sim holds at 0)
    recorder_progress_topic: /recorder/progress  # fast mode: a recorder to wait for ('': none)
    recorder_window: 0.5        # sim s a recorder may lag before the sim waits for it
    recorder_timeout: 2.0       # wall s without its progress: the recorder is not waited for
    force_noise: 2.0            # N, wrist sensor noise (UR10e: about 5 N precision)
    torque_noise: 0.1           # N m
    marker_rate_hz: 20.0        # sim Hz of /sim/belt_markers
