cmake_minimum_required(VERSION 3.25)
project(himm VERSION 0.1.0 DESCRIPTION "Long-term memory service for robot fleets" LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

option(HIMM_BUILD_TESTS "Build the unit and integration tests" ON)
option(HIMM_WERROR "Treat compiler warnings as errors" OFF)
option(HIMM_BUILD_FUZZERS "Build the libFuzzer targets (clang)" OFF)
option(HIMM_UNITY_BUILD "Compile each target's sources in batches (CMake unity builds)" ON)
set(HIMM_SANITIZE "" CACHE STRING
    "Sanitizers for every target: address,undefined or thread (empty = none)")

# Most of a himm source file's compile time is the headers it includes (Fast DDS, CLI11,
# nlohmann/json, Eigen, OpenCV, GoogleTest); compiled eight to a batch, a build takes about
# half the time (docs/robustness.md, "CI time").
if(HIMM_UNITY_BUILD)
  set(CMAKE_UNITY_BUILD ON)
  set(CMAKE_UNITY_BUILD_BATCH_SIZE 8)
endif()

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

add_compile_options(-Wall -Wextra)
if(CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  # What a mutex guards is declared with himm/common/mutex.h's annotations; under clang a
  # read or write without the lock fails the build, in every preset.
  add_compile_options($<$<COMPILE_LANGUAGE:CXX>:-Wthread-safety>
                      $<$<COMPILE_LANGUAGE:CXX>:-Werror=thread-safety>)
endif()
if(HIMM_SANITIZE)
  add_compile_options(-fsanitize=${HIMM_SANITIZE} -fno-omit-frame-pointer)
  add_link_options(-fsanitize=${HIMM_SANITIZE})
  if(HIMM_SANITIZE MATCHES "undefined")
    # A report fails the run instead of scrolling past.
    add_compile_options(-fno-sanitize-recover=undefined)
  endif()
endif()
if(HIMM_BUILD_FUZZERS)
  # Coverage for libFuzzer in every library the targets link; the targets add the driver.
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()
if(HIMM_WERROR)
  add_compile_options(-Werror)
endif()

find_package(fastcdr REQUIRED)
find_package(fastrtps 2.9 REQUIRED)
find_package(Eigen3 REQUIRED NO_MODULE)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
find_package(SQLite3 REQUIRED)
find_package(Protobuf REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(spdlog REQUIRED)
find_package(Threads REQUIRED)
find_package(CURL REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
# himm_common's depth PNG reader inflates with libdeflate.
pkg_check_modules(DEFLATE REQUIRED IMPORTED_TARGET libdeflate)
# himm_bridge's MCAP chunks: LZ4 frames and Zstandard.
pkg_check_modules(LZ4 REQUIRED IMPORTED_TARGET liblz4)
pkg_check_modules(ZSTD REQUIRED IMPORTED_TARGET libzstd)
# himm_store's PostgreSQL backend.
pkg_check_modules(LIBPQ REQUIRED IMPORTED_TARGET libpq)

include(GNUInstallDirs)
include(idl/himm_idl.cmake)

add_subdirectory(idl)
add_subdirectory(common)
add_subdirectory(server)
add_subdirectory(client)
add_subdirectory(sim)

# What an operator installs beside the programs (docs/sdk.md lists every path), in the
# components the Debian packages are made of (deploy/packaging.cmake): server, tools, dev.
# The systemd unit is written at install time for the prefix it goes to (a package's /usr:
# configuration in /etc; any other prefix: PREFIX/etc); the build tree's copy, for the
# tests, has this build's install paths.
foreach(unit himmd:server himm-recorder:recorder)
  string(REPLACE ":" ";" unit "${unit}")
  list(GET unit 0 name)
  list(GET unit 1 component)
  configure_file(deploy/${name}.service.in "${CMAKE_BINARY_DIR}/deploy/${name}.service" @ONLY)
  install(CODE "set(HIMM_UNIT_TEMPLATE \"${PROJECT_SOURCE_DIR}/deploy/${name}.service.in\")
                set(HIMM_UNIT_NAME ${name})
                set(HIMM_DOCDIR_NAME \"${CMAKE_INSTALL_DOCDIR}\")" COMPONENT ${component})
  install(SCRIPT deploy/install_unit.cmake COMPONENT ${component})
endforeach()
install(FILES deploy/himm-recorder.example.yaml DESTINATION ${CMAKE_INSTALL_DATADIR}/himm
        COMPONENT recorder)
install(FILES deploy/himmd.example.yaml deploy/fastdds-profiles.xml
        DESTINATION ${CMAKE_INSTALL_DATADIR}/himm COMPONENT server)
install(DIRECTORY server/prompts/ DESTINATION ${CMAKE_INSTALL_DATADIR}/himm/prompts
        COMPONENT server)
install(DIRECTORY docs/ DESTINATION ${CMAKE_INSTALL_DOCDIR} COMPONENT server
        FILES_MATCHING PATTERN "*.md")
install(PROGRAMS deploy/himm-keystore DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT tools)
install(FILES "${HIMM_ROLES_FILE}" DESTINATION ${CMAKE_INSTALL_DATADIR}/himm/security
        COMPONENT tools)
# The ROS 2 package with the service IDL its .srv files are written from (its idl/ folder).
install(DIRECTORY ros/himm_msgs DESTINATION ${CMAKE_INSTALL_DATADIR}/himm/ros COMPONENT dev)
install(DIRECTORY idl/himm_msgs/srv DESTINATION ${CMAKE_INSTALL_DATADIR}/himm/ros/himm_msgs/idl
        COMPONENT dev)
include(deploy/packaging.cmake)

if(HIMM_BUILD_FUZZERS)
  add_subdirectory(tests/fuzz)
endif()
if(HIMM_BUILD_TESTS)
  enable_language(C)  # the Cyclone DDS test client (tests/interop)
  enable_testing()
  add_subdirectory(tests)
  add_subdirectory(bench)  # uses the test tools (episode generator, child processes)
endif()
