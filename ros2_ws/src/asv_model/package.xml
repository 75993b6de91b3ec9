<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>asv_model</name>
  <version>0.1.0</version>
  <description>The ASV domain model, ROS-free: vessel and scenario (with their shipped YAML files), the one 3-DOF dynamics definition (CasADi, for simulator and MPC) and the RL stage cost.</description>
  <maintainer email="asv-maintainers@example.com">ASV maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>asv_common</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <!-- pip only (requirements.txt; docker/Dockerfile pip-installs it and skips the key) -->
  <exec_depend>casadi</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
