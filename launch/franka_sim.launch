<?xml version="1.0"?>
<!-- The simulated Panda: the franka_control node (PyBullet + controller manager + the Franka
     Hand's franka_gripper actions), the franka_state_controller, TF, the scene of objects, and
     the controller configuration on the parameter server. -->
<launch>
  <!-- Loopback only: ROS 1 has no authentication (README "Network exposure"). FRANKA_PI_EXPOSE=1
       in the environment keeps ROS_IP / ROS_HOSTNAME, so the nodes listen on the network. -->
  <env unless="$(optenv FRANKA_PI_EXPOSE 0)" name="ROS_IP" value="127.0.0.1"/>
  <env unless="$(optenv FRANKA_PI_EXPOSE 0)" name="ROS_HOSTNAME" value="127.0.0.1"/>
  <arg name="gui" default="false" doc="PyBullet GUI window (needs a display)"/>
  <arg name="sim_time" default="false" doc="simulated time: publish /clock, set /use_sim_time"/>
  <arg name="realtime" default="paced" doc="without sim_time: paced (host stalls only delay the robot) or strict (a late cycle is a lost packet, 20 a reflex)"/>
  <arg name="speed" default="1.0" doc="simulated-time pace, x real time; 0 = as fast as possible"/>
  <arg name="rate_limiting" default="true" doc="libfranka's rate limiter on commands"/>
  <arg name="cutoff_frequency" default="100" doc="libfranka's low-pass filter cutoff, Hz (>= 1000: off)"/>
  <arg name="publish_rate" default="30" doc="joint_states / franka_states rate, Hz"/>
  <arg name="clock_rate" default="100" doc="simulated time: /clock messages per wall second at most"/>
  <arg name="sim_config" default="$(find franka_robot_controller_pi)/config/franka_sim.yaml" doc="gains and fault injection"/>
  <arg name="load_gripper" default="true" doc="the Franka Hand (franka_gripper's actions under /franka_gripper); false: a bare flange"/>
  <arg name="robot_ip" default="" doc="accepted for compatibility; unused"/>
  <arg name="arm_id" default="panda" doc="franka_control's arm id; only panda is simulated"/>
  <arg name="rviz" default="false" doc="start RViz with rviz/panda.rviz (rviz/camera.rviz with camera:=true)"/>
  <arg name="scene" default="$(find franka_robot_controller_pi)/config/scene.yaml"
       doc="objects around the robot (table, cube, cylinder), each on TF as its own frame; empty: none"/>
  <arg name="camera" default="false" doc="the wrist RealSense D435: camera node, /camera/... topics (config/camera.yaml)"/>
  <arg name="camera_config" default="$(find franka_robot_controller_pi)/config/camera.yaml" doc="the camera's streams, mount and realism options"/>
  <arg name="realtime_config" default="auto" doc="auto: the 1 kHz loop on SCHED_FIFO in real time where permitted (else one warning); enforce: refuse to start without it, as libfranka; ignore: never"/>
  <arg name="cpu_affinity" default="auto" doc="auto: in simulated time every thread of franka_control on one CPU (the interpreter lock stays on it; real time left to the kernel); none: never; a number: that CPU"/>

  <param name="/use_sim_time" value="$(arg sim_time)"/>
  <param name="robot_description"
         command="$(find franka_robot_controller_pi)/scripts/robot_description load_gripper:=$(arg load_gripper)"/>
  <rosparam if="$(arg load_gripper)" ns="franka_gripper" command="load"
            file="$(find franka_robot_controller_pi)/config/franka_gripper_node.yaml"/>
  <rosparam command="load" file="$(find franka_robot_controller_pi)/config/franka_controllers.yaml"/>
  <param name="franka_state_controller/publish_rate" value="$(arg publish_rate)"/>

  <node name="franka_control" pkg="franka_robot_controller_pi" type="franka_sim_node" output="screen" required="true">
    <param name="gui" value="$(arg gui)"/>
    <param name="sim_time" value="$(arg sim_time)"/>
    <param name="realtime" value="$(arg realtime)"/>
    <param name="speed" value="$(arg speed)"/>
    <param name="clock_rate" value="$(arg clock_rate)"/>
    <param name="rate_limiting" value="$(arg rate_limiting)"/>
    <param name="cutoff_frequency" value="$(arg cutoff_frequency)"/>
    <param name="sim_config" value="$(arg sim_config)"/>
    <param name="load_gripper" value="$(arg load_gripper)"/>
    <param name="robot_ip" value="$(arg robot_ip)"/>
    <param name="arm_id" value="$(arg arm_id)"/>
    <param name="scene" value="$(arg scene)"/>
    <param name="scene_publish_rate" value="$(arg publish_rate)"/>
    <rosparam command="load" file="$(find franka_robot_controller_pi)/config/franka_control_node.yaml"/>
    <param name="realtime_config" value="$(arg realtime_config)"/>
    <param name="cpu_affinity" value="$(arg cpu_affinity)"/>
  </node>

  <node name="state_controller_spawner" pkg="franka_robot_controller_pi" type="spawner" output="screen"
        args="franka_state_controller"/>
  <node name="state_publisher" pkg="franka_robot_controller_pi" type="state_publisher" output="screen"/>

  <!-- The camera renders in a process of its own: the 1 kHz loop never waits for a frame. -->
  <include if="$(arg camera)" file="$(find franka_robot_controller_pi)/launch/camera.launch">
    <arg name="camera_config" value="$(arg camera_config)"/>
    <arg name="scene" value="$(arg scene)"/>
  </include>

  <node if="$(eval arg('rviz') and not arg('camera'))" name="rviz" pkg="rviz" type="rviz"
        args="-d $(find franka_robot_controller_pi)/rviz/panda.rviz"/>
  <node if="$(eval arg('rviz') and arg('camera'))" name="rviz" pkg="rviz" type="rviz"
        args="-d $(find franka_robot_controller_pi)/rviz/camera.rviz"/>
</launch>
