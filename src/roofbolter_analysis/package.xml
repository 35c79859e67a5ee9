<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>roofbolter_analysis</name>
  <version>0.1.0</version>
  <description>Recording (rosbag2-compatible MCAP bags), replay, recovery, scoring (the paper's
    eight performance indices) and figures for the roofbolter rotation control runs.</description>
  <maintainer email="maintainers@roofbolter-control.org">Roofbolter control maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>roofbolter_ros</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>roofbolter_msgs</exec_depend>
  <exec_depend>roofbolter_plant</exec_depend>
  <exec_depend>roofbolter_control</exec_depend>
  <!-- the indices, the in-process noise sweep of compare -->
  <exec_depend>roofbolter_study</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <!-- PyPI: rosbags (rosdistro's key python3-rosbags-pip) -->
  <exec_depend>python3-rosbags-pip</exec_depend>
  <!-- PyPI: mcap (with zstandard and lz4 for compressed chunks); no rosdep key in
       rosdistro: pip install -r requirements.txt -->
  <exec_depend>python3-mcap-pip</exec_depend>
  <!-- PyPI: foxglove-sdk (the live view); no rosdep key in rosdistro: pip install -r
       requirements.txt -->
  <exec_depend>python3-foxglove-sdk-pip</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-websockets</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
