<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pftc_ros</name>
  <version>0.1.0</version>
  <description>Passive fault-tolerant flight control: fault sets, LMI synthesis (Theorem 1/2 of Yu and Zhang 2015, peak-to-peak and LQ/H-infinity baselines), certificates, gains files, and the controller node.</description>
  <maintainer email="pftc@example.org">PFTC project</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>admire_sim_ros</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>pftc_interfaces</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>viz_bridge_ros</exec_depend>
  <exec_depend>python3-cvxpy-pip</exec_depend>
  <exec_depend>python3-dask</exec_depend>
  <exec_depend>python3-distributed</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-pandas</exec_depend>
  <exec_depend>python3-pyarrow</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-threadpoolctl</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-clarabel-pip</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
