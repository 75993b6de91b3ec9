<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>asv_mpc_controller</name>
  <version>0.1.0</version>
  <description>Parametrised MPC policy pi_theta with its sensitivity grad_theta pi_theta, as a ROS node publishing thruster commands.</description>
  <maintainer email="asv-maintainers@example.com">ASV maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>asv_msgs</exec_depend>
  <exec_depend>asv_common</exec_depend>
  <exec_depend>asv_model</exec_depend>
  <exec_depend>asv_sim</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <!-- installed with pip at requirements.txt's version (docker/Dockerfile skips the key) -->
  <exec_depend>python3-scipy</exec_depend>
  <!-- pip only (requirements.txt; docker/Dockerfile pip-installs it and skips the key) -->
  <exec_depend>casadi</exec_depend>
  <exec_depend>gymnasium</exec_depend>
  <!-- pip only (requirements.txt; docker/Dockerfile pip-installs it and skips the key) -->
  <exec_depend>qdldl</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-yaml</test_depend>

  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <test_depend>diagnostic_msgs</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
