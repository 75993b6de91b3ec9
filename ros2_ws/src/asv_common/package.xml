<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>asv_common</name>
  <version>0.1.0</version>
  <description>Plumbing every package of the ASV stack shares: config reading and validation, ROS parameters from config dataclasses, QoS, interface, topic and worker names, delivery and exact repeats of lockstep messages, SIGINT handling, REP 103 frames and the standard messages (odometry, paths, markers, diagnostics), managed (lifecycle) nodes.</description>
  <maintainer email="asv-maintainers@example.com">ASV maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>asv_msgs</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
