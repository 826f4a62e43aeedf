# A robot program against an installed himm SDK, built outside the himm tree:
#   cmake -S examples/robot_client -B build-example -DCMAKE_PREFIX_PATH=/path/to/prefix
#   cmake --build build-example
cmake_minimum_required(VERSION 3.25)
project(himm_robot_client LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(himm 0.1 CONFIG REQUIRED)

option(ROBOT_CLIENT_STATIC "Link libhimm_client.a instead of libhimm_client.so" OFF)
add_executable(robot_client robot_client.cc)
if(ROBOT_CLIENT_STATIC)
  target_link_libraries(robot_client PRIVATE himm::client_static)
else()
  target_link_libraries(robot_client PRIVATE himm::client)
endif()
