<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>agro_common</name>
  <version>0.1.0</version>
  <description>AGRO contracts shared by every node: parameter tables, topics and QoS, node start-up and shutdown, diagnostic names, the actuator gate, the robot model. No numba, no casadi.</description>
  <maintainer email="agro@example.com">AGRO developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>agro_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
