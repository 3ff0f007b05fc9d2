# Node `operator` (the simulated person): a standard ROS 2 parameter file. Every entry is a
# parameter of the node, declared with its range and description in
# hybrid_controller/operator_config.py. These are the defaults; `--ros-args --params-file FILE`
# and `-p name:=value` override them.
simulated_operator:
  ros__parameters:
    # The person's hand (operator_model.OperatorSettings).
    stiffness: 400.0          # N/m, a relaxed human arm guiding a tool
    integral_gain: 1500.0     # N/(m s): they keep pushing until it is right
    damping: 30.0             # N s/m
    reaction_delay: 0.15      # s, visual-motor delay
    force_limit: 30.0         # N
    noise_std: 0.5            # N, hand tremor
    engage_height: 0.06       # m above the target groove: correcting starts
    full_height: 0.02         # m: correcting fully
    integral_limit: 20.0      # N, of the integral term's share of the force
    ease_from: 28.0           # N of belt tension (70 % of the 40 N limit): easing off from here
    ease_gain: 0.0003         # m given way towards the other pulley per N above ease_from
    lookahead: 0.012          # m along what works looked ahead of where the reference was
    rate_hz: 100.0            # push updates per second
    seed: 0                   # of the hand tremor
    stale_after: 0.1          # s without a correction: the robot is not following, let go
    intention: correcting     # correcting (the path onto what works on the real board),
                              # seating (the whole seating motion, paced) or offset
    topics:
      reference: /planner/path  # the path the controller follows (nav_msgs/Path)
    enabled: true             # false: hands off (an uncorrected run)
