# Node `recorder`'s parameters, declared once (generate_parameter_library's layout,
# read by belt_common.parameter_schema). config/recorder.yaml and docs/PARAMETERS.md
# are generated from it: `python -m belt_common.parameter_schema --write`.
recorder:
  topics:
    type: string_array
    default_value:
      - /joint_states
      - /force_torque_sensor_broadcaster/wrench
      - /hybrid_controller/tool_pose
      - /planner/path
      - /planner/trajectory
      - /hybrid_controller/correction
      - /human/wrench
      - /clock
    description: absolute names of the topics recorded in each episode
    read_only: true
  output_dir:
    type: string
    default_value: demos
    description: directory that receives one bag directory per episode
    validation:
      not_empty<>: []
  flush_period:
    type: double
    default_value: 0.5
    description: s between chunk flushes (the most a crash can lose)
    validation:
      bounds<>: [0.05, 10.0]
  queue_depth:
    type: int
    default_value: 5000
    description: 'subscription queue depth per topic (5000: 10 s at 500 Hz, so what DDS
      resends after a moment of starvation fits)'
    read_only: true
    validation:
      bounds<>: [1, 100000]
  max_queued:
    type: int
    default_value: 100000
    description: messages that may wait for the writer before the intake stops taking
      (and a fast-mode sim waits)
    validation:
      bounds<>: [100, 10000000]
  match_timeout:
    type: double
    default_value: 2.0
    description: s ~/start waits for the subscriptions to match their publishers
    validation:
      bounds<>: [0.0, 60.0]
  episode:
    path_id:
      type: string
      default_value: ''
      description: episode metadata 'path_id', read at start and at stop
    operator:
      type: string
      default_value: ''
      description: episode metadata 'operator', read at start and at stop
    seed:
      type: int
      default_value: -1
      description: episode metadata 'seed', read at start and at stop; -1 = none
      validation:
        bounds<>: [-1, 9223372036854775807]
    outcome:
      type: string
      default_value: ''
      description: episode metadata 'outcome', read at start and at stop
    notes:
      type: string
      default_value: ''
      description: episode metadata 'notes', read at start and at stop
