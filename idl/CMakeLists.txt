# In dependency order (the CDR schema resolves a type where it is declared). ros2/ holds
# ROS 2's own interfaces himm uses: builtin_interfaces, std_msgs, diagnostic_msgs,
# geometry_msgs, sensor_msgs, tf2_msgs, nav_msgs, visualization_msgs, vision_msgs,
# action_msgs, std_srvs.
set(HIMM_IDL_FILES
    ros2/builtin_interfaces.idl
    ros2/std_msgs.idl
    ros2/diagnostic_msgs.idl
    ros2/geometry_msgs.idl
    ros2/sensor_msgs.idl
    ros2/tf2_msgs.idl
    ros2/nav_msgs.idl
    ros2/visualization_msgs.idl
    ros2/vision_msgs.idl
    ros2/action_msgs.idl
    ros2/std_srvs.idl
    himm_msgs/msg/Types.idl
    himm_msgs/msg/Events.idl
    himm_msgs/srv/Episodes.idl
    himm_msgs/srv/Episodic.idl
    himm_msgs/srv/Maps.idl
    himm_msgs/srv/Objects.idl
    himm_msgs/srv/Observations.idl
    himm_msgs/srv/Query.idl
    himm_msgs/srv/Rules.idl
    himm_msgs/srv/Server.idl
    himm_msgs/action/RuleActions.idl)

# himm_idl: the DDS types generated from the IDL at build time.
himm_generate_idl(TARGET himm_idl
  INCLUDE_DIR "${CMAKE_CURRENT_SOURCE_DIR}"
  FILES ${HIMM_IDL_FILES})
add_library(himm::idl ALIAS himm_idl)

# The layout of every IDL struct as tables, for checking received samples before decoding
# (himm/wire/cdr_check.h). Generated at build time by himm-cdr-schema from the same files.
add_executable(himm-cdr-schema tools/cdr_schema_gen.cc)
set(cdr_schema_cc "${CMAKE_CURRENT_BINARY_DIR}/generated/cdr_schema.cc")
list(TRANSFORM HIMM_IDL_FILES PREPEND "${CMAKE_CURRENT_SOURCE_DIR}/" OUTPUT_VARIABLE idl_paths)
add_custom_command(
  OUTPUT "${cdr_schema_cc}"
  COMMAND ${CMAKE_COMMAND} -E make_directory "${CMAKE_CURRENT_BINARY_DIR}/generated"
  COMMAND himm-cdr-schema "${cdr_schema_cc}" "${CMAKE_CURRENT_SOURCE_DIR}" ${HIMM_IDL_FILES}
  DEPENDS himm-cdr-schema ${idl_paths}
  COMMENT "himm-cdr-schema: CDR layout tables"
  VERBATIM)

# himm_wire_options: the edge's plain option structs (himm/wire/dds_options.h), for
# configuration code that must not pull in Fast DDS.
add_library(himm_wire_options STATIC src/dds_options.cc)
target_include_directories(himm_wire_options PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)

# himm_wire: the protocol edge shared by server and clients: conversions between wire and
# domain types, participant set-up, QoS, the client-id filter.
add_library(himm_wire STATIC src/codecs.cc src/action_codecs.cc src/convert.cc src/dds.cc
  src/cdr_check.cc src/raw_type.cc src/rmw_samples.cc src/ros_definition.cc src/ros_views.cc "${cdr_schema_cc}")
target_include_directories(himm_wire PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(himm_wire PUBLIC himm_wire_options himm_idl himm_common fastrtps
  PRIVATE spdlog::spdlog)
add_library(himm::wire ALIAS himm_wire)

# The roles himm-keystore grants (share/himm/security/roles.txt), written from the service
# rows by himm-roles. The build tree holds the keystore as installed, bin/himm-keystore
# beside share/himm/security/, so that the tools and tests run it from there
# (HIMM_KEYSTORE_TOOL).
add_executable(himm-roles tools/roles_gen.cc)
target_link_libraries(himm-roles PRIVATE himm_wire)
set(HIMM_ROLES_FILE "${PROJECT_BINARY_DIR}/share/himm/security/roles.txt" CACHE INTERNAL "")
set(HIMM_KEYSTORE_TOOL "${PROJECT_BINARY_DIR}/bin/himm-keystore" CACHE INTERNAL "")
configure_file("${PROJECT_SOURCE_DIR}/deploy/himm-keystore" "${HIMM_KEYSTORE_TOOL}" COPYONLY)
add_custom_command(
  OUTPUT "${HIMM_ROLES_FILE}"
  COMMAND ${CMAKE_COMMAND} -E make_directory "${PROJECT_BINARY_DIR}/share/himm/security"
  COMMAND himm-roles "${HIMM_ROLES_FILE}"
  DEPENDS himm-roles
  COMMENT "himm-roles: the keystore's roles from the service rows"
  VERBATIM)
add_custom_target(himm_roles ALL DEPENDS "${HIMM_ROLES_FILE}")
