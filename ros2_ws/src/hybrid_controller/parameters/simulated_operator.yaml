# Node `simulated_operator`'s parameters, declared once (generate_parameter_library's layout,
# read by belt_common.parameter_schema). config/simulated_operator.yaml and docs/PARAMETERS.md
# are generated from it: `python -m belt_common.parameter_schema --write`.
simulated_operator:
  stiffness:
    type: double
    default_value: 400.0
    description: 'N/m, how firmly the hand pulls the tool to where the person wants it
      (400: a relaxed human arm guiding a tool)'
    read_only: true
    validation:
      bounds<>: [0.0, 10000.0]
  integral_gain:
    type: double
    default_value: 1500.0
    description: 'N/(m s), how the push grows while the tool stays off: the person keeps
      pushing until it is right'
    read_only: true
    validation:
      bounds<>: [0.0, 100000.0]
  damping:
    type: double
    default_value: 30.0
    description: N s/m of the hand
    read_only: true
    validation:
      bounds<>: [0.0, 10000.0]
  reaction_delay:
    type: double
    default_value: 0.15
    description: s, visual-motor delay
    read_only: true
    validation:
      bounds<>: [0.0, 2.0]
  force_limit:
    type: double
    default_value: 30.0
    description: N, the largest push
    read_only: true
    validation:
      bounds<>: [0.0, 200.0]
  noise_std:
    type: double
    default_value: 0.5
    description: N, hand tremor (standard deviation)
    read_only: true
    validation:
      bounds<>: [0.0, 50.0]
  engage_height:
    type: double
    default_value: 0.06
    description: m above the target groove where correcting starts (offset intention)
    read_only: true
    validation:
      bounds<>: [0.0, 1.0]
  full_height:
    type: double
    default_value: 0.02
    description: m above the groove where it is full
    read_only: true
    validation:
      bounds<>: [0.0, 1.0]
  integral_limit:
    type: double
    default_value: 20.0
    description: N, of the integral term's share of the push
    read_only: true
    validation:
      bounds<>: [0.0, 1000.0]
  ease_from:
    type: double
    default_value: 28.0
    description: 'N of belt tension above which the person eases off (correcting intention;
      28: 70 % of the 40 N limit)'
    read_only: true
    validation:
      bounds<>: [0.0, 500.0]
  ease_gain:
    type: double
    default_value: 0.0003
    description: m the person gives way towards the other pulley per N of tension above
      ease_from
    read_only: true
    validation:
      bounds<>: [0.0, 0.01]
  lookahead:
    type: double
    default_value: 0.012
    description: m along what works the person looks ahead of where the reference was
      (correcting intention)
    read_only: true
    validation:
      bounds<>: [0.001, 0.1]
  rate_hz:
    type: double
    default_value: 100.0
    description: push updates per second
    read_only: true
    validation:
      bounds<>: [10.0, 1000.0]
  seed:
    type: int
    default_value: 0
    description: seed of the hand tremor
    read_only: true
    validation:
      bounds<>: [0, 2147483647]
  stale_after:
    type: double
    default_value: 0.1
    description: s without a correction from the controller after which the person lets
      go (the robot is not following)
    validation:
      bounds<>: [0.01, 10.0]
  intention:
    type: string
    default_value: correcting
    description: 'what the person wants: ''correcting'' (the path corrected onto what
      works on the real board, easing off as the belt pulls), ''seating'' (the task''s
      whole seating motion round the real pulley, paced by the reference) or ''offset''
      (the path shifted onto the real pulley near it)'
    read_only: true
    validation:
      one_of<>: [[correcting, seating, offset]]
      not_empty<>: []
  topics:
    reference:
      type: string
      default_value: /planner/path
      description: 'the path (nav_msgs/Path) the controller follows: its duration paces
        the seating intention'
      read_only: true
      validation:
        not_empty<>: []
  enabled:
    type: bool
    default_value: true
    description: 'false: the person keeps their hands off (an uncorrected run)'
