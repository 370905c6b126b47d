# Controller instances for the controller manager (loaded by the launch files).
# Units: parameters ending in _deg / _deg_s are degrees; everything else is SI.
franka_state_controller:
  type: franka_robot_controllers/FrankaStateController
  arm_id: panda
  joint_names: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, panda_joint7]
  publish_rate: 30.0

joint_position_example_controller_pi:
  type: franka_robot_controllers/JointPositionExampleController
  joint_names: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, panda_joint7]
  # Refuse to start unless every joint is within 0.1 rad of the start pose.
  safety_check: true

joint_position_constant_velocity_controller_pi:
  type: franka_robot_controllers/JointPositionConstantVelocityController
  joint_names: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, panda_joint7]
  command_topic: /franka_robot/teleop_cmd
  # The paper's arrival check (0.001 rad ~ 0.057 deg).
  goal_tolerance: 0.001

joint_position_controller_pi:
  type: franka_robot_controllers/JointPositionController
  joint_names: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, panda_joint7]
  command_topic: /franka_robot/teleop_cmd
  # Acceleration = FCI ddq_max / acceleration_divider (the paper's d = 15).
  acceleration_divider: 15.0
  # true: all joints of a goal arrive together.
  synchronize: false
  # goal_reached once the measured position is this close (rad; 0.05 deg).
  goal_tolerance: 0.000872665

joint_velocity_controller_pi:
  type: franka_robot_controllers/JointVelocityController
  joint_names: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, panda_joint7]
  command_topic: /franka_robot/teleop_cmd
  # Ramp acceleration = FCI ddq_max / acceleration_divider.
  acceleration_divider: 15.0

joint_position_jerk_limited_controller_pi:
  type: franka_robot_controllers/JointPositionJerkLimitedController
  joint_names: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, panda_joint7]
  command_topic: /franka_robot/teleop_cmd
  # Fraction of the FCI velocity, acceleration and jerk limits, in (0, 1].
  speed_factor: 1.0
  goal_tolerance: 0.000872665

# Forward-command controllers: <name>/command (std_msgs/Float64MultiArray, 7 values) goes to the
# joints unchanged, as setCommand; only the FCI layer (rate limiter, reflexes) stands between.
joint_group_position_controller:
  type: franka_robot_controllers/JointGroupPositionController
  joint_names: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, panda_joint7]

joint_group_velocity_controller:
  type: franka_robot_controllers/JointGroupVelocityController
  joint_names: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, panda_joint7]
