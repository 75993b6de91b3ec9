<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>asv_learner</name>
  <version>0.1.0</version>
  <description>LSTD-based compatible deterministic policy gradient learner that updates the MPC parameters theta.</description>
  <maintainer email="asv-maintainers@example.com">ASV maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>asv_msgs</exec_depend>
  <exec_depend>asv_common</exec_depend>
  <exec_depend>asv_model</exec_depend>
  <exec_depend>asv_sim</exec_depend>
  <exec_depend>asv_mpc_controller</exec_depend>
  <exec_depend>asv_recording</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- the study (asv_learner.study, baselines): installed with pip at requirements.txt's
       version (docker/Dockerfile skips the keys) -->
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>cma</exec_depend>

  <test_depend>builtin_interfaces</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>rosbags</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
