cmake_minimum_required(VERSION 3.0.2)
project(franka_robot_controller_pi)

find_package(catkin REQUIRED COMPONENTS
  message_generation
  std_msgs
  sensor_msgs
  geometry_msgs
  actionlib_msgs
)

catkin_python_setup()

add_message_files(FILES
  Errors.msg
  FrankaState.msg
  HardwareInterfaceResources.msg
  ControllerState.msg
  JointGoalStatus.msg
)
add_service_files(FILES
  ListControllers.srv
  ListControllerTypes.srv
  LoadController.srv
  UnloadController.srv
  SwitchController.srv
  ReloadControllerLibraries.srv
  ComputeIK.srv
)
add_action_files(FILES
  ErrorRecovery.action
)
generate_messages(DEPENDENCIES std_msgs sensor_msgs geometry_msgs actionlib_msgs)

catkin_package(CATKIN_DEPENDS message_runtime std_msgs sensor_msgs geometry_msgs actionlib_msgs)

file(GLOB PKG_SCRIPTS RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} scripts/*)
catkin_install_python(PROGRAMS ${PKG_SCRIPTS}
  DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

install(FILES franka_robot_controllers_plugin.xml
  DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})
install(DIRECTORY config launch rviz
  DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  find_package(rostest REQUIRED)
  file(GLOB ROSTESTS RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} test/rostest/*.test)
  foreach(t ${ROSTESTS})
    add_rostest(${t})
  endforeach()
endif()
