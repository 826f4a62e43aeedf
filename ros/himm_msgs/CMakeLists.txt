# ROS 2 interface package for himm (build it in a colcon workspace; it is not part of the
# himm CMake build). tests/unit/ros_interface_test.cc checks every file here against the
# IDL in idl/himm_msgs, field by field.
cmake_minimum_required(VERSION 3.8)
project(himm_msgs)
find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
file(GLOB msgs RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} msg/*.msg)
file(GLOB srvs RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} srv/*.srv)
file(GLOB actions RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} action/*.action)
rosidl_generate_interfaces(${PROJECT_NAME} ${msgs} ${srvs} ${actions}
  DEPENDENCIES action_msgs)
ament_export_dependencies(rosidl_default_runtime)
ament_package()
