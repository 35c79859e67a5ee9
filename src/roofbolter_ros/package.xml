<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>roofbolter_ros</name>
  <version>0.1.0</version>
  <description>The ROS contract of the roofbolter rig: topic names relative to the namespace
    /roofbolter, message types, QoS profiles, the stop flag, the spin loop and the main() of
    every node, lockstep flow control, and the project's one YAML 1.2 loader.</description>
  <maintainer email="maintainers@roofbolter-control.org">Roofbolter control maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <!-- the rig's message types, named in names.py and imported by name (node.message_class) -->
  <exec_depend>roofbolter_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>std_msgs</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
