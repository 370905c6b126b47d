<?xml version="1.0"?>
<!-- Cartesian pose control without MoveIt (paper §37-40): the simulated robot, the
     trapezoid controller, /compute_ik, and the follower that turns an interactive marker
     (or franka_robot/target_pose) into joint goals. RViz with rviz:=true.
     Every argument of franka_sim.launch is passed through. -->
<launch>
  <!-- Loopback only: ROS 1 has no authentication (README "Network exposure"). FRANKA_PI_EXPOSE=1
       in the environment keeps ROS_IP / ROS_HOSTNAME, so the nodes listen on the network. -->
  <env unless="$(optenv FRANKA_PI_EXPOSE 0)" name="ROS_IP" value="127.0.0.1"/>
  <env unless="$(optenv FRANKA_PI_EXPOSE 0)" name="ROS_HOSTNAME" value="127.0.0.1"/>
  <arg name="robot_ip" default="" doc="accepted for compatibility; unused"/>
  <arg name="arm_id" default="panda" doc="franka_control's arm id; only panda is simulated"/>
  <arg name="load_gripper" default="true" doc="the Franka Hand (franka_gripper's actions under /franka_gripper); false: a bare flange"/>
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
  <arg name="velocity" default="10.0" doc="joint speed of the follower's goals, deg/s"/>
  <arg name="settle_time" default="0.5" doc="target must be still this long (s) before IK is solved"/>
  <arg name="link" default="panda_hand" doc="link placed at the target (panda_hand, panda_link8, panda_EE)"/>
  <arg name="camera" default="false" doc="the wrist RealSense D435: camera node, /camera/... topics (config/camera.yaml)"/>
  <arg name="camera_config" default="$(find franka_robot_controller_pi)/config/camera.yaml" doc="the camera's streams, mount and realism options"/>
  <arg name="realtime_config" default="auto" doc="auto: the 1 kHz loop on SCHED_FIFO in real time where permitted (else one warning); enforce: refuse to start without it, as libfranka; ignore: never"/>
  <arg name="cpu_affinity" default="auto" doc="auto: in simulated time every thread of franka_control on one CPU (the interpreter lock stays on it; real time left to the kernel); none: never; a number: that CPU"/>

  <include file="$(find franka_robot_controller_pi)/launch/joint_position_controller.launch">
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
    <arg name="controller" value="joint_position_controller_pi"/>
  </include>
  <node name="franka_ik" pkg="franka_robot_controller_pi" type="ik_service" output="screen"/>
  <node name="follow_interactive_marker" pkg="franka_robot_controller_pi" type="follow_interactive_marker"
        output="screen">
    <param name="velocity" value="$(arg velocity)"/>
    <param name="settle_time" value="$(arg settle_time)"/>
    <param name="link" value="$(arg link)"/>
  </node>
</launch>
