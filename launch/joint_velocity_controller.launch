<?xml version="1.0"?>
<!-- The paper's joint_velocity_controller.launch on the simulated robot: the robot, the
     controller configuration, and the velocity controller (or controller:=NAME) spawned.
     Every argument of franka_sim.launch is passed through. -->
<launch>
  <!-- Loopback only: ROS 1 has no authentication (README "Network exposure"). FRANKA_PI_EXPOSE=1
       in the environment keeps ROS_IP / ROS_HOSTNAME, so the nodes listen on the network. -->
  <env unless="$(optenv FRANKA_PI_EXPOSE 0)" name="ROS_IP" value="127.0.0.1"/>
  <env unless="$(optenv FRANKA_PI_EXPOSE 0)" name="ROS_HOSTNAME" value="127.0.0.1"/>
  <arg name="robot_ip" default="" doc="accepted for compatibility; unused"/>
  <arg name="arm_id" default="panda" doc="franka_control's arm id; only panda is simulated"/>
  <arg name="load_gripper" default="true" doc="the Franka Hand (franka_gripper's actions under /franka_gripper); false: a bare flange"/>
  <arg name="controller" default="joint_velocity_controller_pi" doc="controller instance to spawn"/>
  <arg name="command_topic" default="/franka_robot/teleop_cmd_vel"
       doc="joint_velocity_controller_pi's command topic; /franka_robot/teleop_cmd is the paper's topic, shared with the position controllers"/>
  <arg name="gui" default="false" doc="PyBullet GUI window (needs a display)"/>
  <arg name="sim_time" default="false" doc="simulated time: publish /clock, set /use_sim_time"/>
  <arg name="realtime" default="paced" doc="without sim_time: paced (host stalls only delay the robot) or strict (a late cycle is a lost packet, 20 a reflex)"/>
  <arg name="speed" default="1.0" doc="simulated-time pace, x real time; 0 = as fast as possible"/>
  <arg name="rate_limiting" default="true" doc="libfranka's rate limiter on commands"/>
  <arg name="cutoff_frequency" default="100" doc="libfranka's low-pass filter cutoff, Hz (>= 1000: off)"/>
  <arg name="publish_rate" default="30" doc="joint_states / franka_states rate, Hz"/>
  <arg name="clock_rate" default="100" doc="simulated time: /clock messages per wall second at most"/>
  <arg name="sim_config" default="$(find franka_robot_controller_pi)/config/franka_sim.yaml" doc="gains and fault injection"/>
  <arg name="scene" default="$(find franka_robot_controller_pi)/config/scene.yaml" doc="objects around the robot (table, cube, cylinder), each on TF as its own frame; empty: none"/>
  <arg name="rviz" default="false" doc="start RViz with rviz/panda.rviz"/>
  <arg name="camera" default="false" doc="the wrist RealSense D435: camera node, /camera/... topics (config/camera.yaml)"/>
  <arg name="camera_config" default="$(find franka_robot_controller_pi)/config/camera.yaml" doc="the camera's streams, mount and realism options"/>
  <arg name="realtime_config" default="auto" doc="auto: the 1 kHz loop on SCHED_FIFO in real time where permitted (else one warning); enforce: refuse to start without it, as libfranka; ignore: never"/>
  <arg name="cpu_affinity" default="auto" doc="auto: in simulated time every thread of franka_control on one CPU (the interpreter lock stays on it; real time left to the kernel); none: never; a number: that CPU"/>

  <include file="$(find franka_robot_controller_pi)/launch/franka_sim.launch">
    <arg name="realtime_config" value="$(arg realtime_config)"/>
    <arg name="cpu_affinity" value="$(arg cpu_affinity)"/>
    <arg name="camera_config" value="$(arg camera_config)"/>
    <arg name="camera" value="$(arg camera)"/>
    <arg name="robot_ip" value="$(arg robot_ip)"/>
    <arg name="arm_id" value="$(arg arm_id)"/>
    <arg name="load_gripper" value="$(arg load_gripper)"/>
    <arg name="gui" value="$(arg gui)"/>
    <arg name="sim_time" value="$(arg sim_time)"/>
    <arg name="realtime" value="$(arg realtime)"/>
    <arg name="speed" value="$(arg speed)"/>
    <arg name="rate_limiting" value="$(arg rate_limiting)"/>
    <arg name="cutoff_frequency" value="$(arg cutoff_frequency)"/>
    <arg name="publish_rate" value="$(arg publish_rate)"/>
    <arg name="clock_rate" value="$(arg clock_rate)"/>
    <arg name="sim_config" value="$(arg sim_config)"/>
    <arg name="scene" value="$(arg scene)"/>
    <arg name="rviz" value="$(arg rviz)"/>
  </include>
  <!-- After the include: overrides the value config/franka_controllers.yaml loads. -->
  <param name="joint_velocity_controller_pi/command_topic" value="$(arg command_topic)"/>
  <node name="controller_spawner" pkg="franka_robot_controller_pi" type="spawner" output="screen"
        args="$(arg controller)"/>
</launch>
