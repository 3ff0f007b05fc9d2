# Node `policy_server`: a standard ROS 2 parameter file; the parameter is declared with its
# description in bc_policy/policy_server.py. (config/policy.yaml is `train`'s configuration.)
policy_server:
  ros__parameters:
    policy_path: ''             # checkpoint (.safetensors from `train`); empty: serve no policy
