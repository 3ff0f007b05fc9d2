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
  # Where the gripper holds the belt when the task starts (board frame, tool z down): over
  # the far half of the target pulley, 40 mm above the groove plane, the belt taut (about
  # 4 N) from the large pulley's groove over the top of the small one. (Held higher or
  # nearer the large pulley, the strands rise so steeply that the belt rides up over the
  # large pulley's flange.)
  grasp_point: [0.080, 0.0, 0.070]
  # Where the gripper ends (before it lets go): in the target pulley's groove plane,
  # this far from its axis on the side away from the other pulley, clear of the flange.
  goal_radius: 0.024
  # The scripted motion that seats the belt (docs/SIM_BRIDGE.md, "Seating motion"). Via
  # points [angle (rad, about the target's axis from the side away from the large pulley,
  # counterclockwise from above), radius (m from the axis), height (m above the groove
  # plane)], joined along arcs round the axis; the grasp point comes first, the goal last.
  # A point grip brings both strands over the pulley together, so they go into the groove
  # one at a time: swing to one side until the strand on that side slips off the flange
  # and drops into the groove plane, come back to hook it into the groove, swing to the
  # other side for the second strand, come back to the goal.
  seating_motion:
    speed: 0.03             # m/s
    via:
      - [0.0, 0.024, 0.014]      # over the far side: both strands across the flange
      - [0.7854, 0.028, 0.005]   # +45 deg, down: the +y strand slips off the flange
      - [0.7854, 0.027, 0.003]   # into the groove plane
      - [0.0, 0.024, 0.003]      # back: the +y strand hooks into the groove
      - [-0.6109, 0.0235, 0.0035]  # -35 deg, 0.5 mm in: the -y strand rides the flange's
      #                              rim with less stretch (the peak was here: 26 N, now 24)
      - [-1.0472, 0.0245, 0.0035]  # -60 deg: the -y strand slips off the flange
      - [-1.0472, 0.0245, 0.0]   # into the groove plane
      - [0.0, 0.024, 0.0]        # back to the goal: both strands in the groove
