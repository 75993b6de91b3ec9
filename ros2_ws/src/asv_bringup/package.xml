<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>asv_bringup</name>
  <version>0.1.0</version>
  <description>Mission runner, replay of recorded episodes and the run report for the ASV stack.</description>
  <maintainer email="asv-maintainers@example.com">ASV maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>asv_msgs</exec_depend>
  <exec_depend>asv_common</exec_depend>
  <exec_depend>asv_model</exec_depend>
  <exec_depend>asv_sim</exec_depend>
  <exec_depend>asv_mpc_controller</exec_depend>
  <exec_depend>asv_learner</exec_depend>
  <exec_depend>asv_recording</exec_depend>
  <exec_depend>asv_live</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- installed with pip at requirements.txt's version (docker/Dockerfile skips the key) -->
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- installed with pip at requirements.txt's version (docker/Dockerfile skips the key) -->
  <exec_depend>python3-tqdm</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <!-- pip only (requirements.txt; docker/Dockerfile pip-installs it and skips the key) -->
  <test_depend>rosbags</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
