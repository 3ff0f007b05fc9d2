# Node `recorder`: a standard ROS 2 parameter file. Every entry is a parameter of the node,
# declared with its range and description in demo_recorder/recorder.py. These are the
# defaults; `--ros-args --params-file FILE` and `-p name:=value` override them.
recorder:
  ros__parameters:
    topics: [/joint_states, /force_torque_sensor_broadcaster/wrench,
             /hybrid_controller/tool_pose, /planner/path, /planner/trajectory,
             /hybrid_controller/correction, /human/wrench, /clock]
    output_dir: demos           # one bag directory per episode goes here
    flush_period: 0.5           # s between chunk flushes: the most a crash can lose
    queue_depth: 5000           # subscription queue per topic (10 s at 500 Hz)
    max_queued: 100000          # messages waiting for the writer before the intake stops taking
    match_timeout: 2.0          # s ~/start waits for the subscriptions to match
    test:
      writer_stall: 0.0         # TEST ONLY: s the writer sleeps before each flush (a slow disk)
    episode:                    # metadata of the next episode, read at start and at stop
      path_id: ''
      operator: ''
      seed: -1                  # -1: none
      outcome: ''
      notes: ''
