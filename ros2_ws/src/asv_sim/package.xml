<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>asv_sim</name>
  <version>0.1.0</version>
  <description>Vessel simulator (the 'real system'): steps the 3-DOF dynamics of asv_model with disturbances and computes its RL stage cost, lockstep and real-time stepping.</description>
  <maintainer email="asv-maintainers@example.com">ASV maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>asv_msgs</exec_depend>
  <exec_depend>asv_common</exec_depend>
  <exec_depend>asv_model</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <!-- pip only (requirements.txt; docker/Dockerfile pip-installs it and skips the key) -->
  <exec_depend>casadi</exec_depend>
  <exec_depend>gymnasium</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-yaml</test_depend>
  <!-- installed with pip at requirements.txt's version (docker/Dockerfile skips the key) -->
  <test_depend>python3-scipy</test_depend>

  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <test_depend>diagnostic_msgs</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
