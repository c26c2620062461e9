<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>fault_injector_ros</name>
  <version>0.1.0</version>
  <description>Actuator fault specifications and the fault-injection service node.</description>
  <maintainer email="pftc@example.org">PFTC project</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>admire_sim_ros</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>pftc_interfaces</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
