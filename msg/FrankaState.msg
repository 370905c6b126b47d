# Robot state as franka_msgs/FrankaState (the joint-space subset this simulator fills).
uint8 ROBOT_MODE_OTHER=0
uint8 ROBOT_MODE_IDLE=1
uint8 ROBOT_MODE_MOVE=2
uint8 ROBOT_MODE_GUIDING=3
uint8 ROBOT_MODE_REFLEX=4
uint8 ROBOT_MODE_USER_STOPPED=5
uint8 ROBOT_MODE_AUTOMATIC_ERROR_RECOVERY=6

std_msgs/Header header
float64[7] q
float64[7] q_d
float64[7] dq
float64[7] dq_d
float64[7] ddq_d
float64[7] tau_J
float64[7] tau_J_d
float64[7] dtau_J
float64[7] tau_ext_hat_filtered
# End-effector pose in the base frame, 4x4 column-major
float64[16] O_T_EE
float64[6] O_F_ext_hat_K
float64[7] joint_contact
float64[7] joint_collision
float64 time
float64 control_command_success_rate
uint8 robot_mode
Errors current_errors
Errors last_motion_errors
