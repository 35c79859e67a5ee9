<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>roofbolter_control</name>
  <version>0.1.0</version>
  <description>Rotary speed controllers for the hydraulic roofbolter rotation system: SMC-INESO
    and the eight comparison controllers of the paper, as a pure-Python core (no rclpy) plus a
    thin ROS 2 node. SI units throughout (rad, rad/s, A, s).</description>
  <maintainer email="maintainers@roofbolter-control.org">Roofbolter control maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>roofbolter_ros</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>roofbolter_msgs</exec_depend>
  <!-- the design plant file config/hydraulics.yaml (data, read by nominal.py), the node's
       plant-file loader and, until issue 11's merge, the YAML loader (_yaml.py) -->
  <exec_depend>roofbolter_plant</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
