<?xml version="1.0"?>
<!-- The CK61250 feed-drive graph: five model nodes and the recorder, one run of one scenario.
     On a ROS 2 install:  ros2 launch ck_drive ckdrive.launch.xml scenario:=step
     The processes executor of ckdrive run starts its node processes from this file too. -->
<launch>
  <arg name="scenario" default="reversal_disturbance" description="built-in scenario (ckdrive scenarios lists them)"/>
  <arg name="namespace" default="ck" description="namespace of every node and topic of the run"/>
  <arg name="params_file" default="$(find-pkg-share ck_contract)/config/ck61250.yaml"
       description="ROS 2 parameter file of every node (the CK61250 defaults)"/>
  <arg name="bag_path" default="bags/" description="the recorder's bag: a .mcap path, or a folder for scenario_time.mcap"/>

  <node pkg="ck_plant_pkg" exec="plant_node" name="plant" namespace="$(var namespace)" output="screen">
    <param from="$(var params_file)"/>
    <param name="run.scenario" value="$(var scenario)"/>
  </node>
  <node pkg="ck_plant_pkg" exec="injector_node" name="injector" namespace="$(var namespace)" output="screen">
    <param from="$(var params_file)"/>
    <param name="run.scenario" value="$(var scenario)"/>
  </node>
  <node pkg="ck_dob_pkg" exec="dob_node" name="dob" namespace="$(var namespace)" output="screen">
    <param from="$(var params_file)"/>
    <param name="run.scenario" value="$(var scenario)"/>
  </node>
  <node pkg="ck_master_ctrl_pkg" exec="master_node" name="master" namespace="$(var namespace)" output="screen">
    <param from="$(var params_file)"/>
    <param name="run.scenario" value="$(var scenario)"/>
  </node>
  <node pkg="ck_slave_force_pkg" exec="slave_node" name="slave" namespace="$(var namespace)" output="screen">
    <param from="$(var params_file)"/>
    <param name="run.scenario" value="$(var scenario)"/>
  </node>
  <node pkg="ck_drive" exec="recorder_node" name="recorder" namespace="$(var namespace)" output="screen">
    <param from="$(var params_file)"/>
    <param name="run.scenario" value="$(var scenario)"/>
    <param name="recorder.bag_path" value="$(var bag_path)"/>
  </node>
</launch>
