<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>roofbolter_plant</name>
  <version>0.1.0</version>
  <description>Simulated rotation system of a hydraulic roofbolter: valve-controlled hydraulic
    motor (Eq. 1-6 of the SMC-INESO paper), reduced model (Eq. 11), drilling scenarios through
    the rock strata of Table 1, and the ROS 2 plant node.  SI units throughout (REP 103).</description>
  <maintainer email="maintainers@roofbolter-control.org">Roofbolter control maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>roofbolter_ros</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>roofbolter_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
