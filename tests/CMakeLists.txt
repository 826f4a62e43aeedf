find_package(GTest REQUIRED)
# A process-level test gets 180 s; instrumented builds run himmd and the robots 2-3x slower
# (the fleet demo across hosts takes 80 s plain, 208 s under clang ASan + UBSan).
if(HIMM_SANITIZE)
  set(himm_integration_timeout 540)
else()
  set(himm_integration_timeout 180)
endif()
include(GoogleTest)

add_library(himm_synthetic_room STATIC tools/synthetic_room.cc)
target_include_directories(himm_synthetic_room PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/tools)
target_link_libraries(himm_synthetic_room PUBLIC himm_common opencv_core
                      PRIVATE opencv_imgcodecs opencv_imgproc)

add_subdirectory(interop)

add_executable(himm-make-episode tools/make_episode.cc)
target_link_libraries(himm-make-episode PRIVATE himm_synthetic_room himm_common opencv_imgcodecs opencv_imgproc CLI11::CLI11)

add_executable(himm-steady-robot tools/steady_robot.cc)
target_link_libraries(himm-steady-robot PRIVATE himm_client himm_common CLI11::CLI11
                      nlohmann_json::nlohmann_json)

# A "camera driver": a bag's topics published live under their ROS 2 names and QoS.
add_executable(himm-bag-play tools/bag_play.cc)
target_link_libraries(himm-bag-play PRIVATE himm_bridge himm_wire himm_common CLI11::CLI11
                      nlohmann_json::nlohmann_json)

add_library(himm_test_util STATIC unit/test_util.cc)
# PostgreSQL servers of the tests' own (tools/postgres_server.h).
add_library(himm_postgres_server STATIC tools/postgres_server.cc)
target_include_directories(himm_postgres_server PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/tools)
target_link_libraries(himm_postgres_server PUBLIC himm_common PRIVATE PkgConfig::LIBPQ)
# Well-formed random samples of every wire type, and the type supports to decode them.
add_library(himm_cdr_samples STATIC tools/cdr_samples.cc)
# rosbag2 recordings written by the tests (tools/bag_fixtures.h).
add_library(himm_bag_fixtures STATIC tools/bag_fixtures.cc)
target_include_directories(himm_bag_fixtures PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/tools)
target_include_directories(himm_cdr_samples PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/tools)
target_link_libraries(himm_cdr_samples PUBLIC himm_wire)
target_link_libraries(himm_bag_fixtures PUBLIC himm_cdr_samples himm_bridge himm_wire GTest::gtest
  PRIVATE SQLite::SQLite3 opencv_imgcodecs)
add_executable(himm-fuzz-seeds tools/fuzz_seeds.cc)
target_link_libraries(himm-fuzz-seeds PRIVATE himm_cdr_samples himm_test_util himm_wire
  himm_bridge)
# A local OpenAI chat-completions server for the remote reasoner's tests.
add_library(himm_fake_chat STATIC tools/fake_chat.cc)
target_include_directories(himm_fake_chat PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/tools)
target_link_libraries(himm_fake_chat PUBLIC PkgConfig::HTTPLIB nlohmann_json::nlohmann_json
                      GTest::gtest opencv_imgcodecs)
target_link_libraries(himm_test_util PUBLIC himm_common GTest::gtest opencv_core)

# Unit tests: white-box, they may include private headers of the libraries under test. One
# binary per subsystem, linking the library it tests (and what that library links), so a
# test that reaches past its subsystem shows in its link line; `himm_unit_tests` builds them
# all.
add_custom_target(himm_unit_tests)
function(himm_unit_test_binary name)
  cmake_parse_arguments(arg "" "" "SOURCES;LIBS;PRIVATE_INCLUDES" ${ARGN})
  add_executable(himm_${name}_tests ${arg_SOURCES})
  target_include_directories(himm_${name}_tests PRIVATE ${arg_PRIVATE_INCLUDES})
  target_compile_definitions(himm_${name}_tests PRIVATE HIMM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_link_libraries(himm_${name}_tests PRIVATE himm_test_util ${arg_LIBS} GTest::gtest_main)
  gtest_discover_tests(himm_${name}_tests DISCOVERY_TIMEOUT 30 PROPERTIES LABELS unit)
  add_dependencies(himm_unit_tests himm_${name}_tests)
endfunction()

himm_unit_test_binary(common
  SOURCES unit/child_process_test.cc unit/codec_test.cc unit/depth_png_test.cc
          unit/episode_format_test.cc
          unit/occupancy_map_test.cc unit/validation_test.cc
  LIBS himm_common himm_synthetic_room opencv_imgcodecs opencv_imgproc PkgConfig::DEFLATE)
himm_unit_test_binary(wire
  SOURCES unit/cdr_check_test.cc unit/episode_fields_test.cc unit/ros_definition_test.cc
          unit/ros_interface_test.cc
          unit/service_codec_test.cc unit/wire_test.cc
  LIBS himm_wire himm_cdr_samples)
target_compile_definitions(himm_wire_tests PRIVATE HIMM_ROLES_FILE="${HIMM_ROLES_FILE}"
  HIMM_CMAKE_COMMAND="${CMAKE_COMMAND}")
add_dependencies(himm_wire_tests himm_roles)
himm_unit_test_binary(bridge
  SOURCES unit/bag_test.cc unit/episode_bag_test.cc unit/feed_config_test.cc unit/mcap_test.cc
          unit/keyframes_test.cc
          unit/ros_messages_test.cc
          unit/transform_buffer_test.cc
  LIBS himm_bridge himm_bag_fixtures himm_cdr_samples opencv_imgcodecs PkgConfig::DEFLATE
       PkgConfig::LZ4 PkgConfig::ZSTD yaml-cpp)
target_compile_definitions(himm_bridge_tests PRIVATE HIMM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
himm_unit_test_binary(storage
  SOURCES unit/fault_injection_test.cc tools/fault_vfs.cc
  LIBS himm_store SQLite::SQLite3
  PRIVATE_INCLUDES ${PROJECT_SOURCE_DIR}/server/storage ${CMAKE_CURRENT_SOURCE_DIR}/tools)
himm_unit_test_binary(index
  SOURCES unit/semantic_index_test.cc unit/vector_index_test.cc
  LIBS himm_index himm_postgres_server SQLite::SQLite3 PkgConfig::LIBPQ
  PRIVATE_INCLUDES ${PROJECT_SOURCE_DIR}/server/storage)
himm_unit_test_binary(embedders
  SOURCES unit/embedders_test.cc
  LIBS himm_embedders himm_synthetic_room opencv_imgcodecs)
himm_unit_test_binary(reasoning
  SOURCES unit/decomposition_test.cc unit/deviation_test.cc unit/reasoner_test.cc
          unit/region_proposer_test.cc unit/rule_extraction_test.cc
  LIBS himm_reasoning himm_synthetic_room)
himm_unit_test_binary(episodic
  SOURCES unit/mapper_test.cc unit/object_tracker_test.cc
  LIBS himm_episodic himm_synthetic_room himm_postgres_server opencv_imgcodecs SQLite::SQLite3
       PkgConfig::LIBPQ
  PRIVATE_INCLUDES ${PROJECT_SOURCE_DIR}/server/storage)
himm_unit_test_binary(service
  SOURCES unit/access_policy_test.cc unit/config_test.cc unit/rule_retrieval_test.cc
          unit/store_test.cc unit/worker_pool_test.cc
  LIBS himm_service himm_synthetic_room himm_postgres_server SQLite::SQLite3 PkgConfig::LIBPQ
       opencv_imgcodecs
  PRIVATE_INCLUDES ${PROJECT_SOURCE_DIR}/server/storage)
himm_unit_test_binary(agent
  SOURCES unit/planner_test.cc unit/robot_config_test.cc unit/rule_validation_test.cc
          unit/sim_test.cc
  LIBS himm_sim himm_agent himm_embedders himm_synthetic_room
  PRIVATE_INCLUDES ${PROJECT_SOURCE_DIR}/client/agent/src)

# Integration tests: himmd and himmctl as real processes over DDS on loopback. Node.js runs
# the independent MCAP readers of tests/interop/mcap (installed by deploy/install-deps.sh).
find_program(HIMM_NODE node REQUIRED)
add_executable(himm_integration_tests
  integration/agent_test.cc
  integration/bag_import_test.cc
  integration/changing_world_test.cc
  integration/diagnostics_test.cc
  integration/episodic_test.cc
  integration/harness.cc
  integration/readme_test.cc
  integration/recorder_test.cc
  integration/region_proposal_test.cc
  integration/ros_views_test.cc
  integration/rules_test.cc
  integration/himmctl_test.cc
  integration/mcap_export_test.cc
  integration/security_test.cc
  integration/server_test.cc
  integration/systemd_test.cc
  integration/testbed_test.cc)
target_compile_definitions(himm_integration_tests PRIVATE
  HIMMD_BIN="$<TARGET_FILE:himmd>"
  HIMMCTL_BIN="$<TARGET_FILE:himmctl>"
  HIMM_SIM_BIN="$<TARGET_FILE:himm-sim>"
  MAKE_EPISODE_BIN="$<TARGET_FILE:himm-make-episode>"
  STEADY_ROBOT_BIN="$<TARGET_FILE:himm-steady-robot>"
  HIMM_RECORDER_BIN="$<TARGET_FILE:himm-recorder>"
  BAG_PLAY_BIN="$<TARGET_FILE:himm-bag-play>"
  HIMM_CYCLONE_CAMERA_BIN="$<TARGET_FILE:himm-cyclone-camera>"
  HIMM_UNIT_FILE="${CMAKE_BINARY_DIR}/deploy/himmd.service"
  HIMM_KEYSTORE_TOOL="${HIMM_KEYSTORE_TOOL}"
  HIMM_NODE_BIN="${HIMM_NODE}"
  HIMM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(himm_integration_tests PRIVATE
  himm_test_util himm_synthetic_room himm_fake_chat himm_client himm_sim nlohmann_json::nlohmann_json
  himm_bag_fixtures himm_bridge himm_postgres_server opencv_imgcodecs
  GTest::gtest_main)
add_dependencies(himm_integration_tests himmd himmctl himm-make-episode himm-sim himm-steady-robot
  himm-recorder himm-bag-play himm-cyclone-camera himm_roles)
# Robustness: himmd against hostile and careless clients (raw CDR, geometry, images).
add_executable(himm_robustness_tests integration/harness.cc integration/robustness_test.cc
  integration/poisoned_input_test.cc)
target_compile_definitions(himm_robustness_tests PRIVATE
  HIMMD_BIN="$<TARGET_FILE:himmd>"
  HIMMCTL_BIN="$<TARGET_FILE:himmctl>"
  MAKE_EPISODE_BIN="$<TARGET_FILE:himm-make-episode>"
  HIMM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(himm_robustness_tests PRIVATE
  himm_test_util himm_cdr_samples himm_client opencv_imgcodecs SQLite::SQLite3
  nlohmann_json::nlohmann_json GTest::gtest_main)
add_dependencies(himm_robustness_tests himmd himmctl himm-make-episode)
gtest_discover_tests(himm_robustness_tests DISCOVERY_TIMEOUT 30
  PROPERTIES LABELS "integration;robustness" TIMEOUT ${himm_integration_timeout})

# Model endpoints: the remote clients against local servers speaking their protocols.
add_executable(himm_endpoint_tests integration/remote_embedder_test.cc
  integration/remote_reasoner_test.cc integration/scoring_test.cc)
target_compile_definitions(himm_endpoint_tests PRIVATE HIMM_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  HIMM_SCORE_BIN="$<TARGET_FILE:himm-score>")
target_link_libraries(himm_endpoint_tests PRIVATE
  himm_test_util himm_synthetic_room himm_fake_chat opencv_imgcodecs himm_server_core himm_scoring
  PkgConfig::HTTPLIB nlohmann_json::nlohmann_json GTest::gtest_main)
add_dependencies(himm_endpoint_tests himm-score)
gtest_discover_tests(himm_endpoint_tests DISCOVERY_TIMEOUT 30 PROPERTIES LABELS integration)

gtest_discover_tests(himm_integration_tests DISCOVERY_TIMEOUT 30
  PROPERTIES LABELS integration TIMEOUT ${himm_integration_timeout})

# Public headers stand alone and need no Fast DDS (client.h needs nothing beyond the standard
# library, Eigen and himm): tests/tools/check_headers.cmake, one test per library.
find_path(HIMM_EIGEN_DIR Eigen/Core PATH_SUFFIXES eigen3 REQUIRED)
set(himm_header_includes
    ${PROJECT_SOURCE_DIR}/common/include ${PROJECT_SOURCE_DIR}/idl/include
    ${PROJECT_SOURCE_DIR}/client/include ${PROJECT_SOURCE_DIR}/client/agent/include
    ${PROJECT_SOURCE_DIR}/sim/include ${HIMM_EIGEN_DIR} ${OpenCV_INCLUDE_DIRS})
foreach(dir common client client/agent sim)
  file(GLOB headers CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/${dir}/include/himm/*/*.h)
  if(dir STREQUAL "common")
    list(APPEND headers ${PROJECT_SOURCE_DIR}/idl/include/himm/wire/dds_options.h)
  endif()
  string(REPLACE "/" "_" name "${dir}")
  add_test(NAME PublicHeaders.${name}
           COMMAND ${CMAKE_COMMAND} -DCXX=${CMAKE_CXX_COMPILER} "-DINCLUDES=${himm_header_includes}"
                   "-DHEADERS=${headers}"
                   "-DSTRICT=${PROJECT_SOURCE_DIR}/client/include/himm/client/client.h;${PROJECT_SOURCE_DIR}/idl/include/himm/wire/dds_options.h"
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/tools/check_headers.cmake)
  set_tests_properties(PublicHeaders.${name} PROPERTIES LABELS headers)
endforeach()

# Each server subsystem's headers, with the include directories of its own library alone (its
# target's, transitively): a header that needs a library its subsystem does not link fails.
foreach(pair storage:himm_store vecmath:himm_vecmath index:himm_index embedders:himm_embedders
             rules:himm_rules reasoning:himm_reasoning episodic:himm_episodic
             semantic:himm_semantic service:himm_service dds:himm_dds_edge)
  string(REPLACE ":" ";" pair "${pair}")
  list(GET pair 0 folder)
  list(GET pair 1 target)
  file(GLOB headers CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/server/${folder}/include/himm/server/*.h)
  add_test(NAME PublicHeaders.server_${folder}
           COMMAND ${CMAKE_COMMAND} -DCXX=${CMAKE_CXX_COMPILER}
                   "-DINCLUDES=$<TARGET_PROPERTY:${target},INTERFACE_INCLUDE_DIRECTORIES>"
                   "-DHEADERS=${headers}" -P ${CMAKE_CURRENT_SOURCE_DIR}/tools/check_headers.cmake)
  set_tests_properties(PublicHeaders.server_${folder} PROPERTIES LABELS headers)
endforeach()

# The ROS 2 bridge's headers, with its library's include directories alone.
file(GLOB bridge_headers CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/client/bridge/include/himm/bridge/*.h)
add_test(NAME PublicHeaders.bridge
         COMMAND ${CMAKE_COMMAND} -DCXX=${CMAKE_CXX_COMPILER}
                 "-DINCLUDES=$<TARGET_PROPERTY:himm_bridge,INTERFACE_INCLUDE_DIRECTORIES>"
                 "-DHEADERS=${bridge_headers}" -P ${CMAKE_CURRENT_SOURCE_DIR}/tools/check_headers.cmake)
set_tests_properties(PublicHeaders.bridge PROPERTIES LABELS headers)

# Exactly the headers the SDK installs: each alone, all of them closed (no himm header
# outside the set), and every one strict: no OpenCV, Fast DDS, JSON, YAML or logging library.
set(sdk_headers)
foreach(header IN LISTS HIMM_SDK_HEADERS)
  list(APPEND sdk_headers ${PROJECT_SOURCE_DIR}/${header})
endforeach()
add_test(NAME PublicHeaders.sdk
         COMMAND ${CMAKE_COMMAND} -DCXX=${CMAKE_CXX_COMPILER} "-DINCLUDES=${himm_header_includes}"
                 "-DHEADERS=${sdk_headers}" -DCLOSED=ON "-DSTRICT=${sdk_headers}"
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/tools/check_headers.cmake)
set_tests_properties(PublicHeaders.sdk PROPERTIES LABELS headers)

# The annotations of himm/common/mutex.h do what the clang tree relies on: a snippet that
# holds its locks compiles, each way of touching guarded state without them is refused
# (tests/tools/check_thread_safety.cmake). clang 14 is installed by deploy/install-deps.sh.
find_program(HIMM_CLANGXX NAMES clang++-14 clang++ REQUIRED)
file(GLOB thread_safety_snippets CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/data/thread_safety/*.cc)
foreach(snippet IN LISTS thread_safety_snippets)
  get_filename_component(name ${snippet} NAME_WE)
  set(expect fail)
  if(name STREQUAL "locked")
    set(expect pass)
  endif()
  add_test(NAME ThreadSafety.${name}
           COMMAND ${CMAKE_COMMAND} -DCLANG=${HIMM_CLANGXX} -DINCLUDE=${PROJECT_SOURCE_DIR}/common/include
                   -DSOURCE=${snippet} -DEXPECT=${expect}
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/tools/check_thread_safety.cmake)
  set_tests_properties(ThreadSafety.${name} PROPERTIES LABELS headers)
endforeach()

# The SDK: installed into an empty prefix, the out-of-tree example built against it alone
# (find_package, shared and static, and pkg-config) and run against the installed himmd.
add_test(NAME SdkTest.AnOutOfTreeRobotBuildsAgainstTheInstalledSdkAndRuns
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tools/sdk_test.sh ${CMAKE_BINARY_DIR}
                 ${PROJECT_SOURCE_DIR} $<TARGET_FILE:himm-make-episode>)
set_tests_properties(SdkTest.AnOutOfTreeRobotBuildsAgainstTheInstalledSdkAndRuns
                     PROPERTIES LABELS sdk TIMEOUT 600)

# The Debian packages: made with cpack, installed with dpkg -i on this (root) machine, himmd
# run with the unit's command line as the package's himm user, then purged.
add_test(NAME DebTest.ThePackagesInstallAndHimmdServesAsItsUnitRunsIt
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tools/deb_test.sh ${CMAKE_BINARY_DIR})
set_tests_properties(DebTest.ThePackagesInstallAndHimmdServesAsItsUnitRunsIt
                     PROPERTIES LABELS sdk TIMEOUT 600)
