# Node `planner`'s parameters, declared once (generate_parameter_library's layout,
# read by belt_common.parameter_schema). config/planner.yaml and docs/PARAMETERS.md
# are generated from it: `python -m belt_common.parameter_schema --write`.
planner:
  path:
    timesteps:
      type: int
      default_value: 50
      description: joint configurations per path (T), start included
      validation:
        bounds<>: [3, 500]
    nominal_duration:
      type: double
      default_value: 8.0
      description: s, path duration unless the velocity limit needs longer
      validation:
        bounds<>: [0.5, 120.0]
    velocity_scale:
      type: double
      default_value: 0.3
      description: fraction of the joint velocity limits
      validation:
        bounds<>: [0.01, 1.0]
    length_weight:
      type: double
      default_value: 10000.0
      description: 'weight of the joint path length cost: weight x the sum of squared
        joint steps (problem.py)'
      validation:
        bounds<>: [0.001, 1000000000.0]
  force:
    lower:
      type: double
      default_value: 1.0
      description: N, least belt force along the path
      validation:
        bounds<>: [0.0, 500.0]
    upper:
      type: double
      default_value: 35.0
      description: N, largest belt force along the path
      validation:
        bounds<>: [0.0, 500.0]
  hunt_crossley:
    k:
      type: double
      default_value: 1500.0
      description: N/m^beta, Hunt-Crossley stiffness (F = k d^beta + lam d^beta d_dot;
        `identify` writes this section)
      validation:
        bounds<>: [1.0e-06, 1000000000.0]
    beta:
      type: double
      default_value: 1.0
      description: Hunt-Crossley exponent
      validation:
        bounds<>: [0.1, 5.0]
    lam:
      type: double
      default_value: 0.0
      description: N s/m^(beta+1), Hunt-Crossley damping
      validation:
        bounds<>: [-1000000000.0, 1000000000.0]
  collision:
    d_safe:
      type: double
      default_value: 0.003
      description: m, clearance kept to the board
      validation:
        bounds<>: [0.0, 0.1]
    d_check:
      type: double
      default_value: 0.03
      description: m, pairs closer than this are linearised
      validation:
        bounds<>: [0.0, 0.5]
  orientation:
    max_tilt:
      type: double
      default_value: 0.1745
      description: rad, tool z axis from straight down
      validation:
        bounds<>: [0.0, 1.5]
  tolerances:
    waypoint:
      type: double
      default_value: 0.002
      description: m a returned path may miss a waypoint by
      validation:
        bounds<>: [1.0e-06, 0.05]
    goal:
      type: double
      default_value: 0.001
      description: m a returned path may miss the goal by
      validation:
        bounds<>: [1.0e-06, 0.05]
    force:
      type: double
      default_value: 0.2
      description: N a returned path may leave the band by
      validation:
        bounds<>: [1.0e-06, 50.0]
    collision:
      type: double
      default_value: 0.0005
      description: m a returned path may come inside d_safe by
      validation:
        bounds<>: [1.0e-06, 0.05]
    tilt:
      type: double
      default_value: 0.005
      description: sine of the tilt
      validation:
        bounds<>: [1.0e-06, 0.5]
  solver:
    trust_box:
      type: double
      default_value: 0.1
      description: rad, initial trust region half-width (the solver's defaults are trajopt_sco's,
        DESIGN.md)
      validation:
        bounds<>: [0.0001, 3.0]
    min_trust_box:
      type: double
      default_value: 0.0001
      description: rad, the trust box below which it stops
      validation:
        bounds<>: [1.0e-08, 0.1]
    improve_ratio:
      type: double
      default_value: 0.25
      description: accept above this true/model ratio
      validation:
        bounds<>: [0.01, 0.99]
    trust_shrink:
      type: double
      default_value: 0.1
      description: trust box factor after a rejected step
      validation:
        bounds<>: [0.01, 0.99]
    trust_expand:
      type: double
      default_value: 1.5
      description: trust box factor after an accepted step
      validation:
        bounds<>: [1.01, 10.0]
    initial_penalty:
      type: double
      default_value: 10.0
      description: first penalty weight (mu0)
      validation:
        bounds<>: [0.001, 1000000.0]
    penalty_scale:
      type: double
      default_value: 10.0
      description: penalty raise factor (mu <- scale mu)
      validation:
        bounds<>: [1.01, 1000.0]
    max_penalty_increases:
      type: int
      default_value: 5
      description: penalty raises before giving up
      validation:
        bounds<>: [0, 20]
    max_iterations:
      type: int
      default_value: 50
      description: QP solves per penalty level
      validation:
        bounds<>: [1, 1000]
    min_approx_improve:
      type: double
      default_value: 0.0001
      description: 'convergence: least model improvement worth another step'
      validation:
        bounds<>: [1.0e-12, 1.0]
  waypoints:
    angle_tolerance:
      type: double
      default_value: 0.1
      description: rad, how far round the target pulley a waypoint may lie from its seating
        via point (the task's via points, task_board.yaml task.seating_motion, move with
        the target pulley; a batch path draws each waypoint in this box, a plan takes
        the point of it nearest the via point that the belt model passes in the force
        band; the last via point, the goal, is not moved)
      validation:
        bounds<>: [0.0, 0.5]
    radius_tolerance:
      type: double
      default_value: 0.001
      description: m, how far from the via point radially (from the target axis)
      validation:
        bounds<>: [0.0, 0.01]
    height_tolerance:
      type: double
      default_value: 0.001
      description: m, how far from the via point in height (above the groove plane)
      validation:
        bounds<>: [0.0, 0.01]
  batch:
    count:
      type: int
      default_value: 100
      description: paths per batch
      validation:
        bounds<>: [1, 100000]
    seed:
      type: int
      default_value: 0
      description: seed of the waypoint randomisation
      validation:
        bounds<>: [0, 2147483647]
    workers:
      type: int
      default_value: 2
      description: worker processes
      validation:
        bounds<>: [1, 64]
    output_dir:
      type: string
      default_value: offline_paths
      description: directory that receives batch bags (`~/generate` and `generate_paths`)
      validation:
        not_empty<>: []
    start:
      type: string
      default_value: current
      description: 'where `~/generate`''s paths start: the robot''s current configuration,
        or its home (the experiment''s start, the same to the bit in every run, so a rerun
        plans the same paths)'
      validation:
        one_of<>: [[current, home]]
        not_empty<>: []
