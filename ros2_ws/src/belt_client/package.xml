<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>belt_client</name>
  <version>0.1.0</version>
  <description>A Python client for a running simulated cell: reset, measure the pulley, plan, follow, record and evaluate one episode, through the graph's topics, services and parameters.</description>
  <maintainer email="dev@belt-assembly.invalid">Belt assembly team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>belt_common</exec_depend>
  <exec_depend>belt_description</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <test_depend>sim_bridge</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
