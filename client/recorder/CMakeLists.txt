# himm-recorder: a ROS 2 robot's standard topics streamed into himmd (docs/ros2.md).
add_library(himm_recorder STATIC recorder.cc)
target_include_directories(himm_recorder PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>)
target_link_libraries(himm_recorder PUBLIC himm_bridge himm_client PRIVATE himm_wire
  spdlog::spdlog)

add_executable(himm-recorder main.cc)
target_link_libraries(himm-recorder PRIVATE himm_recorder himm_common CLI11::CLI11
  nlohmann_json::nlohmann_json spdlog::spdlog)
install(TARGETS himm-recorder RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT recorder)
