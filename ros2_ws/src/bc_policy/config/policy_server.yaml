# Node `policy_server`: a standard ROS 2 parameter file; the parameter is declared with its
# description in bc_policy/policy_server.py. (config/policy.yaml is `train`'s configuration.)
policy_server:
  ros__parameters:
    policy_path: ''             # checkpoint (.safetensors from `train`); empty: serve no policy
    verify:                     # every served path is checked (as the planner's are)
      clearance: 0.0            # m from the board and pulleys at every pose: never touching
      max_tilt: 0.1745          # rad from straight down (the planner's bound)
