# as controller_manager_msgs/HardwareInterfaceResources
string hardware_interface
string[] resources
