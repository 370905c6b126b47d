# as controller_manager_msgs/ControllerState
string name
string state
string type
HardwareInterfaceResources[] claimed_resources
