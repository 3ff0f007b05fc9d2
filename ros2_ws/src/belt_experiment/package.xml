<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>belt_experiment</name>
  <version>0.2.0</version>
  <description>The paper's experiment end to end on the simulated cell: identification, offline paths, human-corrected demonstrations, behaviour cloning, held-out evaluation and the report.</description>
  <maintainer email="dev@belt-assembly.invalid">Belt assembly team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>belt_bringup</exec_depend>
  <exec_depend>belt_client</exec_depend>
  <exec_depend>belt_common</exec_depend>
  <exec_depend>belt_description</exec_depend>
  <exec_depend>sim_bridge</exec_depend>
  <exec_depend>hybrid_controller</exec_depend>
  <exec_depend>belt_planner</exec_depend>
  <exec_depend>demo_recorder</exec_depend>
  <exec_depend>bc_policy</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
