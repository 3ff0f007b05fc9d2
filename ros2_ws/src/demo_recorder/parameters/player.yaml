# Node `player`'s parameters, declared once (generate_parameter_library's layout,
# read by belt_common.parameter_schema). config/player.yaml and docs/PARAMETERS.md
# are generated from it: `python -m belt_common.parameter_schema --write`.
player:
  bag:
    type: string
    default_value: ''
    description: bag directory or .mcap file to play
    read_only: true
  rate:
    type: double
    default_value: 1.0
    description: playback speed factor
    read_only: true
    validation:
      bounds<>: [0.01, 100.0]
  loop:
    type: bool
    default_value: false
    description: start again at the end
    read_only: true
  start_offset:
    type: double
    default_value: 0.0
    description: s after the first message to start from
    read_only: true
    validation:
      bounds<>: [0.0, 1000000.0]
  topics:
    type: string_array
    default_value: []
    description: 'topics to play (empty: all)'
    read_only: true
  clock_hz:
    type: double
    default_value: 0.0
    description: 'publish /clock with the bag time at this rate (0: off; a recorded /clock
      is then not played)'
    read_only: true
    validation:
      bounds<>: [0.0, 1000.0]
  wait_for_subscribers:
    type: double
    default_value: 0.0
    description: wait up to this many s for every topic to have a subscriber
    read_only: true
    validation:
      bounds<>: [0.0, 600.0]
