# himm_idl: the DDS types generated from the IDL at build time.
himm_generate_idl(TARGET himm_idl
  INCLUDE_DIR "${CMAKE_CURRENT_SOURCE_DIR}"
  FILES
    himm_msgs/msg/Types.idl
    himm_msgs/srv/Episodes.idl
    himm_msgs/srv/Episodic.idl
    himm_msgs/srv/Maps.idl
    himm_msgs/srv/Observations.idl
    himm_msgs/srv/Query.idl
    himm_msgs/srv/Rules.idl
    himm_msgs/srv/Server.idl)
add_library(himm::idl ALIAS himm_idl)

# himm_wire: the protocol edge shared by server and clients: conversions between wire and
# domain types, participant set-up, QoS, the client-id filter.
add_library(himm_wire STATIC src/convert.cc src/dds.cc)
target_include_directories(himm_wire PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(himm_wire PUBLIC himm_idl himm_common fastrtps)
add_library(himm::wire ALIAS himm_wire)
