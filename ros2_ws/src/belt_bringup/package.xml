<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>belt_bringup</name>
  <version>0.2.0</version>
  <description>The simulated cell's node graph: its launch file, its ROS parameter files, and `bringup`, which starts the same processes without ros2 launch.</description>
  <maintainer email="dev@belt-assembly.invalid">Belt assembly team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>belt_common</exec_depend>
  <exec_depend>belt_description</exec_depend>
  <exec_depend>sim_bridge</exec_depend>
  <exec_depend>hybrid_controller</exec_depend>
  <exec_depend>belt_planner</exec_depend>
  <exec_depend>demo_recorder</exec_depend>
  <exec_depend>bc_policy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- lockstep_episode: one recorded lockstep episode, read back with rosbags -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rosbags</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
