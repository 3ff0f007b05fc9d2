# Node `planner` (belt_planner): the offline path optimiser. A standard ROS 2 parameter file:
# every entry is a parameter of the node with its dotted name (`force.upper`), declared
# with the range and description in belt_planner/planner_config.py. These are the
# defaults; `--ros-args --params-file FILE` and `-p force.upper:=30.0` override them.
planner:
  ros__parameters:
    path:
      timesteps: 50            # joint configurations per path (T), start included
      nominal_duration: 8.0    # s, the path's duration unless the velocity limit needs longer
      velocity_scale: 0.3      # fraction of the joint velocity limits a path may use
      length_weight: 10000.0   # cost = weight * sum of squared joint steps (see problem.py)
    force:                     # belt force band kept along the whole path (N)
      lower: 1.0
      upper: 35.0
    hunt_crossley:             # F = k d^beta + lam d^beta d_dot; `identify` writes this section
      k: 1500.0                # N/m^beta
      beta: 1.0
      lam: 0.0                 # N s/m^(beta+1)
    collision:
      d_safe: 0.003            # m, clearance kept between robot and board
      d_check: 0.03            # m, pairs closer than this enter the subproblem
    orientation:
      max_tilt: 0.1745         # rad, largest angle between the tool z axis and straight down
    tolerances:                # a path is returned only if every constraint holds this well
      waypoint: 0.002          # m
      goal: 0.001              # m
      force: 0.2               # N
      collision: 0.0005        # m
      tilt: 0.005              # of the tilt constraint's sine
    solver:                    # trajopt_sco defaults (DESIGN.md)
      trust_box: 0.1
      min_trust_box: 0.0001
      improve_ratio: 0.25
      trust_shrink: 0.1
      trust_expand: 1.5
      initial_penalty: 10.0
      penalty_scale: 10.0
      max_penalty_increases: 5
      max_iterations: 50
      min_approx_improve: 0.0001
    # The waypoints are the task's seating via points (task_board.yaml, task.seating_motion,
    # read through TaskBoard): about the target pulley, so they move with it. Each may lie in
    # a box of these half-widths about its via point; a batch path draws it there (the
    # "various waypoints"), a plan takes the nearest point of the box the belt model passes
    # in the force band. The last via point is the goal, which is not moved.
    waypoints:
      angle_tolerance: 0.1     # rad round the target pulley's axis
      radius_tolerance: 0.001  # m from its axis
      height_tolerance: 0.001  # m above its groove plane
    batch:                     # `~/generate` and `generate_paths`
      count: 100
      seed: 0
      workers: 2
      output_dir: offline_paths
      start: current           # `~/generate` from the robot's configuration now; `home`: from
                               # its home (the experiment's, so a rerun plans the same paths)
