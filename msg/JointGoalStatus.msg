# Progress of a joint position controller (published on <controller>/status).
std_msgs/Header header
string controller
# Goal in rad for each joint (the whole arm, panda_joint1..7 order)
string[] name
float64[] goal
float64[] commanded
float64[] measured
# True while a motion is being commanded
bool active
# True once every joint's command reached its goal at rest and the measured
# position is within goal_tolerance
bool goal_reached
# Counts accepted goals; a client waits for goal_reached with the seq it sent
uint32 goal_seq
