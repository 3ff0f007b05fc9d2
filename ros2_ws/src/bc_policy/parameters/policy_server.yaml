# Node `policy_server`'s parameters, declared once (generate_parameter_library's layout,
# read by belt_common.parameter_schema). config/policy_server.yaml and docs/PARAMETERS.md
# are generated from it: `python -m belt_common.parameter_schema --write`.
policy_server:
  policy_path:
    type: string
    default_value: ''
    description: 'policy checkpoint (.safetensors from `train`); empty: serve no policy'
    read_only: true
  verify:
    clearance:
      type: double
      default_value: 0.0
      description: 'm a served path keeps the robot from the board and pulleys at every
        pose (every served path is checked as the planner''s are; 0: never touching)'
      validation:
        bounds<>: [0.0, 0.05]
    max_tilt:
      type: double
      default_value: 0.1745
      description: 'rad a served path may tilt the tool from straight down (0.1745: the
        planner''s bound)'
      validation:
        bounds<>: [0.0, 1.57]
