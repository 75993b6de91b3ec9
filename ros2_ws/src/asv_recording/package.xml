<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>asv_recording</name>
  <version>0.1.0</version>
  <description>Episode recording of the ASV stack: MCAP episode writer and reader (rosbag2 layout, integrity checks), message definitions and the recorder node.</description>
  <maintainer email="asv-maintainers@example.com">ASV maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- the recorded types (imported by name, their .msg files read from share/) -->
  <exec_depend>asv_msgs</exec_depend>
  <exec_depend>asv_common</exec_depend>
  <!-- pip only (requirements.txt; docker/Dockerfile pip-installs it and skips the key) -->
  <exec_depend>mcap</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-numpy</test_depend>
  <!-- pip only (requirements.txt; docker/Dockerfile pip-installs it and skips the key) -->
  <test_depend>rosbags</test_depend>

  <test_depend>builtin_interfaces</test_depend>
  <test_depend>visualization_msgs</test_depend>
  <test_depend>diagnostic_msgs</test_depend>
  <test_depend>geometry_msgs</test_depend>
  <test_depend>tf2_msgs</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
