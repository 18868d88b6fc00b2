<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>quav_controller</name>
  <version>0.1.0</version>
  <description>Distributed consensus formation controllers for quadrotors: Nussbaum fault-tolerant, PID and AFO baselines.</description>
  <maintainer email="dev@quav-ftc.invalid">quav-ftc developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>quav_msgs_py</exec_depend>
  <exec_depend>quav_fault_detector</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
