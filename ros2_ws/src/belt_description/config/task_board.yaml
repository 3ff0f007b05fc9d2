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
