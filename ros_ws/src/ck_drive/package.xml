<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ck_drive</name>
  <version>0.1.0</version>
  <description>Step schedule, scenarios, executors (direct, composed, processes), MCAP recorder and the ckdrive command line.</description>
  <maintainer email="maintainers@ckdrive.invalid">ckdrive maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>ck_contract</exec_depend>
  <exec_depend>ck_dob_pkg</exec_depend>
  <exec_depend>ck_master_ctrl_pkg</exec_depend>
  <exec_depend>ck_plant_pkg</exec_depend>
  <exec_depend>ck_slave_force_pkg</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-zstandard</exec_depend>
  <exec_depend>python3-foxglove-sdk-pip</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-websockets</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
