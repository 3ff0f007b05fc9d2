# UR10e + belt gripper: which URDF, which frames, the joint order of the UR ROS 2 driver
# and the limits the planner and controller respect. Angles in radians.
urdf: ur10e_belt.urdf          # under share/belt_description/urdf/
base_frame: base_link
tool_frame: tool0
gripper_frame: gripper_tcp     # where the gripper holds the belt
joint_names:                   # order of /joint_states commands in the UR driver
  - shoulder_pan_joint
  - shoulder_lift_joint
  - elbow_joint
  - wrist_1_joint
  - wrist_2_joint
  - wrist_3_joint
# Planning narrows the URDF limits (+-2 pi) to avoid wrapping the cables; elbow +-pi.
planning_position_limits:
  shoulder_pan_joint: [-3.141592653589793, 3.141592653589793]
  shoulder_lift_joint: [-3.141592653589793, 0.0]
  elbow_joint: [-3.141592653589793, 3.141592653589793]
  wrist_1_joint: [-6.283185307179586, 6.283185307179586]
  wrist_2_joint: [-6.283185307179586, 6.283185307179586]
  wrist_3_joint: [-6.283185307179586, 6.283185307179586]
# Start pose: gripper_tcp at the task's grasp point (config/task_board.yaml, task.grasp_point)
# holding the belt taut from the pulley it is looped on, tool z pointing down.
home:
  shoulder_pan_joint: -0.2252
  shoulder_lift_joint: -1.1682
  elbow_joint: 1.9628
  wrist_1_joint: -2.3653
  wrist_2_joint: -1.5708
  wrist_3_joint: -0.2252
