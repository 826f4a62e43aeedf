# libhimm_client: the C++ API over DDS.
add_library(himm_client src/client.cc src/rule_validation.cc)
# Its Impl holds types of its anonymous namespace, which gcc allows only in the file it
# compiles, not in one a unity batch includes.
set_source_files_properties(src/client.cc PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)
target_include_directories(himm_client PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(himm_client PUBLIC himm_wire himm_common PRIVATE Threads::Threads)
set_target_properties(himm_client PROPERTIES POSITION_INDEPENDENT_CODE ON)
add_library(himm::client ALIAS himm_client)

add_subdirectory(bridge)
add_subdirectory(himmctl)
add_subdirectory(recorder)
add_subdirectory(agent)
add_subdirectory(sdk)
