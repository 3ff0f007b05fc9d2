# WRS2020 assembly task board, belt sub-task. Lengths in metres, angles in radians.
# `board` frame: centre of the plate's top surface, z up along the pulley axes.
board:
  base_T_board:            # board pose in the robot's base_link frame
    xyz: [0.70, 0.0, 0.0]
    rpy: [0.0, 0.0, 0.0]
  plate: {size_x: 0.30, size_y: 0.20, thickness: 0.012}
pulleys:
  large:                   # the belt starts looped on this one
    center_xy: [-0.065, 0.0]
    pitch_diameter: 0.060
    flange_diameter: 0.070
    groove_height: 0.030
    groove_width: 0.0050
    flange_thickness: 0.003
    hub_diameter: 0.030
  small:                   # the robot stretches the belt over this one
    center_xy: [0.065, 0.0]
    pitch_diameter: 0.030
    flange_diameter: 0.040
    groove_height: 0.030
    groove_width: 0.0050
    flange_thickness: 0.003
    hub_diameter: 0.015
belt:
  cross_section_diameter: 0.004   # round polyurethane belt
  loop_length: 0.400              # centre line, unstretched
task:
  looped_on: large
  target: small
  # Where the gripper holds the belt when the task starts (board frame, tool z down):
  # above the middle of the board, the belt taut from the large pulley's groove.
  grasp_point: [0.0, 0.0, 0.157]
  # Where the gripper ends (before it lets go): in the target pulley's groove plane,
  # this far from its axis on the side away from the other pulley, clear of the flange.
  goal_radius: 0.024
