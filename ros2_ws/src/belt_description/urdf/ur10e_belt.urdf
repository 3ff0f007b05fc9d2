<?xml version="1.0"?>
<!--
  UR10e with a simple belt gripper, written from Universal Robots' published DH parameters
  (d = [0.1807, 0, 0, 0.17415, 0.11985, 0.11655] m, a = [0, -0.6127, -0.57155, 0, 0, 0] m,
  alpha = [pi/2, 0, 0, pi/2, -pi/2, 0]), link masses and joint limits.

  Frames follow the UR ROS description: `base_link` (REP-103) -> `base_link_inertia`
  (rotated pi about z; the DH chain starts here) -> shoulder_link ... wrist_3_link -> `flange`
  -> `tool0`. Each joint origin is the DH step written in modified form:
  xyz = (a[i-1], -d[i] sin(alpha[i-1]), d[i] cos(alpha[i-1])), rpy = (alpha[i-1], 0, 0).
  `base` is the frame the UR controller reports poses in.

  Collision geometry is cylinders sized like the real links (housing radius 76 mm at the
  shoulder, 60 mm upper-arm tube, 45 mm forearm and wrists). Inertias treat each link as a
  solid cylinder of the published mass; they matter only to the simulation's servos.
-->
<robot name="ur10e_belt">
  <link name="base_link">
    <!-- a frame, not a body: negligible mass so simulators do not invent one -->
    <inertial><mass value="1e-6"/><inertia ixx="1e-9" ixy="0" ixz="0" iyy="1e-9" iyz="0" izz="1e-9"/></inertial>
  </link>
  <link name="base_link_inertia">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.00911" ixy="0" ixz="0" iyy="0.00911" iyz="0" izz="0.01155"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><cylinder radius="0.076" length="0.1"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><cylinder radius="0.076" length="0.1"/></geometry>
    </collision>
  </link>
  <joint name="base_link-base_link_inertia" type="fixed">
    <parent link="base_link"/>
    <child link="base_link_inertia"/>
    <origin xyz="0 0 0" rpy="0 0 3.141592653589793"/>
  </joint>

  <link name="shoulder_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="7.369"/>
      <inertia ixx="0.03520" ixy="0" ixz="0" iyy="0.03520" iyz="0" izz="0.02128"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.076" length="0.2"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.076" length="0.2"/></geometry>
    </collision>
  </link>
  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link_inertia"/>
    <child link="shoulder_link"/>
    <origin xyz="0 0 0.1807" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="2.0943951023931953" effort="330.0"/>
  </joint>

  <link name="upper_arm_link">
    <inertial>
      <origin xyz="-0.30635 0 0.176" rpy="0 1.5707963267948966 0"/>
      <mass value="13.051"/>
      <inertia ixx="0.42003" ixy="0" ixz="0" iyy="0.42003" iyz="0" izz="0.02349"/>
    </inertial>
    <visual>
      <origin xyz="-0.30635 0 0.176" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.06" length="0.6127"/></geometry>
    </visual>
    <collision>
      <origin xyz="-0.30635 0 0.176" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.06" length="0.6127"/></geometry>
    </collision>
    <collision>
      <!-- elbow housing, on the elbow axis -->
      <origin xyz="-0.6127 0 0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.2"/></geometry>
    </collision>
  </link>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm_link"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="2.0943951023931953" effort="330.0"/>
  </joint>

  <link name="forearm_link">
    <inertial>
      <origin xyz="-0.285775 0 0.04" rpy="0 1.5707963267948966 0"/>
      <mass value="3.989"/>
      <inertia ixx="0.11061" ixy="0" ixz="0" iyy="0.11061" iyz="0" izz="0.00404"/>
    </inertial>
    <visual>
      <origin xyz="-0.285775 0 0.04" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.045" length="0.57155"/></geometry>
    </visual>
    <collision>
      <origin xyz="-0.285775 0 0.04" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.045" length="0.57155"/></geometry>
    </collision>
  </link>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="forearm_link"/>
    <origin xyz="-0.6127 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" velocity="3.141592653589793" effort="150.0"/>
  </joint>

  <link name="wrist_1_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="2.1"/>
      <inertia ixx="0.00358" ixy="0" ixz="0" iyy="0.00358" iyz="0" izz="0.00213"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.12"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.12"/></geometry>
    </collision>
  </link>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/>
    <child link="wrist_1_link"/>
    <origin xyz="-0.57155 0 0.17415" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.141592653589793" effort="56.0"/>
  </joint>

  <link name="wrist_2_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.98"/>
      <inertia ixx="0.00338" ixy="0" ixz="0" iyy="0.00338" iyz="0" izz="0.00200"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.12"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.12"/></geometry>
    </collision>
  </link>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/>
    <child link="wrist_2_link"/>
    <origin xyz="0 -0.11985 7.338756879282587e-18" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.141592653589793" effort="56.0"/>
  </joint>

  <link name="wrist_3_link">
    <inertial>
      <origin xyz="0 0 -0.025" rpy="0 0 0"/>
      <mass value="0.615"/>
      <inertia ixx="0.00044" ixy="0" ixz="0" iyy="0.00044" iyz="0" izz="0.00062"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.025" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.05"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 -0.025" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.05"/></geometry>
    </collision>
  </link>
  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/>
    <child link="wrist_3_link"/>
    <origin xyz="0 0.11655 7.136580784738701e-18" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.141592653589793" effort="56.0"/>
  </joint>

  <!-- UR description's tool frames: flange (x out of the flange) and tool0 (z out of it). -->
  <link name="flange">
    <!-- a frame, not a body: negligible mass so simulators do not invent one -->
    <inertial><mass value="1e-6"/><inertia ixx="1e-9" ixy="0" ixz="0" iyy="1e-9" iyz="0" izz="1e-9"/></inertial>
  </link>
  <joint name="wrist_3-flange" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="flange"/>
    <origin xyz="0 0 0" rpy="0 -1.5707963267948966 -1.5707963267948966"/>
  </joint>
  <link name="tool0">
    <!-- a frame, not a body: negligible mass so simulators do not invent one -->
    <inertial><mass value="1e-6"/><inertia ixx="1e-9" ixy="0" ixz="0" iyy="1e-9" iyz="0" izz="1e-9"/></inertial>
  </link>
  <joint name="flange-tool0" type="fixed">
    <parent link="flange"/>
    <child link="tool0"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 1.5707963267948966"/>
  </joint>

  <!-- A simple two-finger gripper body; the belt is held at gripper_tcp, 150 mm out of tool0. -->
  <link name="gripper_link">
    <inertial>
      <origin xyz="0 0 0.07" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.00102" ixy="0" ixz="0" iyy="0.00102" iyz="0" izz="0.00040"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.07" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.14"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0.07" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.14"/></geometry>
    </collision>
  </link>
  <joint name="tool0-gripper_link" type="fixed">
    <parent link="tool0"/>
    <child link="gripper_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="gripper_tcp">
    <!-- a frame, not a body: negligible mass so simulators do not invent one -->
    <inertial><mass value="1e-6"/><inertia ixx="1e-9" ixy="0" ixz="0" iyy="1e-9" iyz="0" izz="1e-9"/></inertial>
  </link>
  <joint name="gripper_link-gripper_tcp" type="fixed">
    <parent link="gripper_link"/>
    <child link="gripper_tcp"/>
    <origin xyz="0 0 0.15" rpy="0 0 0"/>
  </joint>

  <!-- The controller's reporting frame, as in the UR description. -->
  <link name="base">
    <!-- a frame, not a body: negligible mass so simulators do not invent one -->
    <inertial><mass value="1e-6"/><inertia ixx="1e-9" ixy="0" ixz="0" iyy="1e-9" iyz="0" izz="1e-9"/></inertial>
  </link>
  <joint name="base_link-base_fixed_joint" type="fixed">
    <parent link="base_link"/>
    <child link="base"/>
    <origin xyz="0 0 0" rpy="0 0 3.141592653589793"/>
  </joint>
</robot>
