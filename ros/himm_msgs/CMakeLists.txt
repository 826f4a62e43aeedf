# ROS 2 interface package for himm (build it in a colcon workspace; it is not part of the
# himm CMake build). The messages and actions are here; the services are written from the
# IDL himmd is built from (srv_from_idl.cmake) into the build tree, so that a service is
# described once. HIMM_IDL_DIR is that IDL: the repository's idl/himm_msgs when the package
# is built from a clone, its own idl/ folder when it is built from an installed himm
# (share/himm/ros/himm_msgs). tests/unit/ros_interface_test.cc checks the messages, the
# actions and the written services against the IDL, field by field.
cmake_minimum_required(VERSION 3.8)
project(himm_msgs)
find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/idl/srv")
  set(default_idl "${CMAKE_CURRENT_SOURCE_DIR}/idl")
else()
  set(default_idl "${CMAKE_CURRENT_SOURCE_DIR}/../../idl/himm_msgs")
endif()
set(HIMM_IDL_DIR "${default_idl}" CACHE PATH "The himm IDL (holding srv/*.idl)")
include(srv_from_idl.cmake)
set(srv_root "${CMAKE_CURRENT_BINARY_DIR}/himm_srv")
himm_srv_from_idl("${HIMM_IDL_DIR}" "${srv_root}/srv" srv_names)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${HIMM_IDL_DIR}/srv")
set(srvs)
foreach(name IN LISTS srv_names)
  # rosidl takes a file outside the package as "<absolute base>:<path under it>".
  list(APPEND srvs "${srv_root}:srv/${name}")
endforeach()
file(GLOB msgs RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} msg/*.msg)
file(GLOB actions RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} action/*.action)
rosidl_generate_interfaces(${PROJECT_NAME} ${msgs} ${srvs} ${actions}
  DEPENDENCIES action_msgs)
ament_export_dependencies(rosidl_default_runtime)
ament_package()
