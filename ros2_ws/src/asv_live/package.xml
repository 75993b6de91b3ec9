<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>asv_live</name>
  <version>0.1.0</version>
  <description>Live view of the ASV stack: a bridge serving the ROS graph's topics over the Foxglove WebSocket protocol (Foxglove SDK), and a Foxglove layout of the mission.</description>
  <maintainer email="asv-maintainers@example.com">ASV maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <!-- the forwarded types (imported by name, their .msg files read from share/) -->
  <exec_depend>asv_msgs</exec_depend>
  <exec_depend>asv_common</exec_depend>
  <exec_depend>asv_recording</exec_depend>
  <!-- the default topics' other types (imported by name) -->
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <!-- pip only (requirements.txt; docker/Dockerfile pip-installs it and skips the key) -->
  <exec_depend>foxglove-sdk</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-yaml</test_depend>
  <test_depend>geometry_msgs</test_depend>
  <!-- pip only (requirements.txt; docker/Dockerfile pip-installs it and skips the key) -->
  <test_depend>websockets</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
