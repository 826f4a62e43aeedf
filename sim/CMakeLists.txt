# himm_sim: procedural houses, the rendered RGB-D robot with its noise models, tasks and
# ground truth (docs/simulator.md).
add_library(himm_sim STATIC
  src/house.cc
  src/world.cc
  src/tasks.cc
  src/episode_runner.cc
  src/testbed.cc
  src/robot_config.cc)
target_include_directories(himm_sim PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(himm_sim PUBLIC himm_agent himm_common opencv_core nlohmann_json::nlohmann_json
  PRIVATE opencv_imgproc opencv_imgcodecs)
target_sources(himm_sim PRIVATE src/fleet.cc)

add_executable(himm-sim tools/himm_sim.cc)
target_compile_definitions(himm-sim PRIVATE HIMMD_BIN="$<TARGET_FILE:himmd>"
  HIMM_KEYSTORE_TOOL="${HIMM_KEYSTORE_TOOL}"
  HIMM_TESTBED_TOOL="${PROJECT_SOURCE_DIR}/deploy/himm-testbed")
target_link_libraries(himm-sim PRIVATE himm_sim CLI11::CLI11 opencv_imgcodecs Threads::Threads)
add_dependencies(himm-sim himmd himm_roles)
install(TARGETS himm-sim RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT tools)
