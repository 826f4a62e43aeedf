# Clients on other DDS stacks, built from the project's IDL by their own tools: what a robot
# team without libhimm_client writes (docs/protocol.md, "Any DDS client").
find_package(CycloneDDS 0.10 CONFIG REQUIRED)

# Cyclone's idlc on the same IDL himmd is built from: @final classic CDR, no type information
# (Fast DDS 2.9 sends none either); types registered under the ROS 2 names at run time.
idlc_generate(TARGET himm_cyclone_types
  FILES ${PROJECT_SOURCE_DIR}/idl/ros2/builtin_interfaces.idl
        ${PROJECT_SOURCE_DIR}/idl/ros2/action_msgs.idl
        ${PROJECT_SOURCE_DIR}/idl/himm_msgs/msg/Types.idl
        ${PROJECT_SOURCE_DIR}/idl/himm_msgs/srv/Server.idl
        ${PROJECT_SOURCE_DIR}/idl/himm_msgs/srv/Episodes.idl
        ${PROJECT_SOURCE_DIR}/idl/himm_msgs/srv/Episodic.idl
        ${PROJECT_SOURCE_DIR}/idl/himm_msgs/action/RuleActions.idl
  INCLUDES ${PROJECT_SOURCE_DIR}/idl
  BASE_DIR ${PROJECT_SOURCE_DIR}/idl
  DEFAULT_EXTENSIBILITY final
  # ROS 2's unique_identifier_msgs/UUID has a member uuid, which IDL's case-insensitive
  # rules forbid; fastddsgen runs case-sensitive too (-cs).
  FEATURES case-sensitive
  NO_TYPE_INFO)

# rmw_cyclonedds_cpp's service layout around the same messages, one file per included IDL
# (the project's IDL files have no include guards).
idlc_generate(TARGET himm_rmw_cyclonedds_types
  FILES ${CMAKE_CURRENT_SOURCE_DIR}/rmw_server.idl
        ${CMAKE_CURRENT_SOURCE_DIR}/rmw_episodes.idl
        ${CMAKE_CURRENT_SOURCE_DIR}/rmw_episodic.idl
        ${CMAKE_CURRENT_SOURCE_DIR}/rmw_actions.idl
  INCLUDES ${PROJECT_SOURCE_DIR}/idl
  DEFAULT_EXTENSIBILITY final
  FEATURES case-sensitive
  NO_TYPE_INFO)
target_link_libraries(himm_rmw_cyclonedds_types INTERFACE himm_cyclone_types)
# idlc's rules depend only on the files they compile, and idlc writes the types a file
# includes into its own output: so any change to the project's IDL regenerates them all.
file(GLOB HIMM_IDL_FILES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/idl/himm_msgs/*/*.idl
     ${PROJECT_SOURCE_DIR}/idl/ros2/*.idl)
foreach(out rmw_server rmw_episodes rmw_episodic rmw_actions himm_msgs/msg/Types
        himm_msgs/srv/Server himm_msgs/srv/Episodes himm_msgs/srv/Episodic
        himm_msgs/action/RuleActions)
  add_custom_command(OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/${out}.c APPEND DEPENDS ${HIMM_IDL_FILES})
endforeach()

# A camera driver's topics: ROS 2's sensor_msgs, tf2_msgs and std_srvs, and Trigger in
# rmw_cyclonedds_cpp's layout.
idlc_generate(TARGET himm_cyclone_ros_types
  FILES ${PROJECT_SOURCE_DIR}/idl/ros2/std_msgs.idl
        ${PROJECT_SOURCE_DIR}/idl/ros2/geometry_msgs.idl
        ${PROJECT_SOURCE_DIR}/idl/ros2/sensor_msgs.idl
        ${PROJECT_SOURCE_DIR}/idl/ros2/tf2_msgs.idl
        ${PROJECT_SOURCE_DIR}/idl/ros2/std_srvs.idl
  INCLUDES ${PROJECT_SOURCE_DIR}/idl
  BASE_DIR ${PROJECT_SOURCE_DIR}/idl
  DEFAULT_EXTENSIBILITY final
  FEATURES case-sensitive
  NO_TYPE_INFO)
target_link_libraries(himm_cyclone_ros_types INTERFACE himm_cyclone_types)
idlc_generate(TARGET himm_rmw_trigger_types
  FILES ${CMAKE_CURRENT_SOURCE_DIR}/rmw_trigger.idl
  INCLUDES ${PROJECT_SOURCE_DIR}/idl
  DEFAULT_EXTENSIBILITY final
  FEATURES case-sensitive
  NO_TYPE_INFO)
target_link_libraries(himm_rmw_trigger_types INTERFACE himm_cyclone_ros_types)

add_library(himm_cyclone_common STATIC cyclone_common.c)
set_target_properties(himm_cyclone_common PROPERTIES C_STANDARD 11 C_STANDARD_REQUIRED ON)
target_link_libraries(himm_cyclone_common PUBLIC CycloneDDS::ddsc)

add_executable(himm-cyclone-client cyclone_client.c)
set_target_properties(himm-cyclone-client PROPERTIES C_STANDARD 11 C_STANDARD_REQUIRED ON)
target_link_libraries(himm-cyclone-client PRIVATE himm_cyclone_common himm_cyclone_types
                      himm_rmw_cyclonedds_types)

# A ROS 2 action client on rmw_cyclonedds_cpp's layout, running /himm/distill_rules.
add_executable(himm-cyclone-action-client cyclone_action_client.c)
# open_memstream is POSIX 2008.
set_target_properties(himm-cyclone-action-client PROPERTIES C_STANDARD 11 C_STANDARD_REQUIRED ON)
target_compile_definitions(himm-cyclone-action-client PRIVATE _POSIX_C_SOURCE=200809L)
target_link_libraries(himm-cyclone-action-client PRIVATE himm_cyclone_common himm_cyclone_types
                      himm_rmw_cyclonedds_types)

# The Cyclone client against himmd, as fresh processes: first call answered, answers as
# himmctl's.
add_executable(himm_interop_tests interop_test.cc ${PROJECT_SOURCE_DIR}/tests/integration/harness.cc)
target_compile_definitions(himm_interop_tests PRIVATE
  HIMMD_BIN="$<TARGET_FILE:himmd>"
  HIMMCTL_BIN="$<TARGET_FILE:himmctl>"
  MAKE_EPISODE_BIN="$<TARGET_FILE:himm-make-episode>"
  HIMM_CYCLONE_CLIENT_BIN="$<TARGET_FILE:himm-cyclone-client>"
  HIMM_CYCLONE_ACTION_CLIENT_BIN="$<TARGET_FILE:himm-cyclone-action-client>"
  HIMM_RMW_FASTRTPS_CLIENT_BIN="$<TARGET_FILE:himm-rmw-fastrtps-client>"
  HIMM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(himm_interop_tests PRIVATE
  himm_test_util himm_client nlohmann_json::nlohmann_json GTest::gtest_main)
add_dependencies(himm_interop_tests himmd himmctl himm-make-episode himm-cyclone-client
                 himm-cyclone-action-client himm-rmw-fastrtps-client)
gtest_discover_tests(himm_interop_tests DISCOVERY_TIMEOUT 30
  PROPERTIES LABELS "integration;interop" TIMEOUT 300)

# rmw_fastrtps_cpp's service behaviour on Fast DDS, with the project's generated types.
add_executable(himm-rmw-fastrtps-client rmw_fastrtps_client.cc)
target_link_libraries(himm-rmw-fastrtps-client PRIVATE himm_wire himm_common CLI11::CLI11
                      nlohmann_json::nlohmann_json)

# A ROS 2 camera driver on Cyclone DDS: colour, depth, camera_info, /tf and /tf_static under
# ROS 2 names and QoS, and calls of himm-recorder's Trigger services as rmw_cyclonedds does.
add_executable(himm-cyclone-camera cyclone_camera.c)
set_target_properties(himm-cyclone-camera PROPERTIES C_STANDARD 11 C_STANDARD_REQUIRED ON)
target_link_libraries(himm-cyclone-camera PRIVATE himm_cyclone_common himm_rmw_trigger_types m)
