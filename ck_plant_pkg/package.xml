<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ck_plant_pkg</name>
  <version>0.1.0</version>
  <description>Plant integrator and cutting-force injector nodes of the CK61250 dual-motor rack drive, with their pure models.</description>
  <maintainer email="maintainers@ckdrive.invalid">ckdrive maintainers</maintainer>
  <license>Apache-2.0</license>
  <build_depend>python3-numba</build_depend>
  <exec_depend>ck_contract</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-setuptools</exec_depend>
  <test_depend>python3-numba</test_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
