# The SDK a robot team links (docs/sdk.md): libhimm_client and libhimm_agent, shared
# (SOVERSION) and static, their public headers, a CMake package (find_package(himm)) and a
# pkg-config file. In-tree targets keep using the internal static libraries; these wrap them.

set(HIMM_SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR})
set(internal himm_client himm_common himm_wire_options himm_wire himm_idl himm_proto)
set_target_properties(himm_wire himm_wire_options himm_agent PROPERTIES
                      POSITION_INDEPENDENT_CODE ON)

# Shared: everything a public header declares is in it (whole archives of the client, the
# common model and the option structs), the rest of the edge only as far as it is used.
# (Linker flags, not $<LINK_LIBRARY:WHOLE_ARCHIVE>: the same archives also arrive as plain
# transitive dependencies, which CMake refuses to mix with a feature.)
function(himm_whole_archives target)
  set(files)
  foreach(t IN LISTS ARGN)
    list(APPEND files "$<TARGET_FILE:${t}>")
  endforeach()
  target_link_options(${target} PRIVATE "LINKER:--whole-archive" ${files}
                      "LINKER:--no-whole-archive")
  add_dependencies(${target} ${ARGN})
endfunction()
add_library(himm_client_shared SHARED sdk_anchor.cc)
himm_whole_archives(himm_client_shared himm_client himm_common himm_wire_options)
# The rest of the edge as far as the client uses it, and what the archives link.
# No installed header includes OpenCV: it stays inside the library.
target_link_libraries(himm_client_shared PRIVATE himm_client opencv_core
  PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json)
# The agent's own code only: the client and the common model come from libhimm_client.so.
add_library(himm_agent_shared SHARED sdk_anchor.cc)
himm_whole_archives(himm_agent_shared himm_agent)
target_link_libraries(himm_agent_shared PRIVATE opencv_imgproc PUBLIC himm_client_shared)
foreach(lib client agent)
  set_target_properties(himm_${lib}_shared PROPERTIES
    OUTPUT_NAME himm_${lib} VERSION ${PROJECT_VERSION} SOVERSION ${HIMM_SOVERSION}
    EXPORT_NAME ${lib})
  target_include_directories(himm_${lib}_shared INTERFACE
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
endforeach()
target_link_libraries(himm_client_shared PRIVATE Threads::Threads)

# Static: one archive each, merged from the internal archives (ar MRI scripts), so a static
# link needs libhimm_client.a and the Debian libraries alone.
function(himm_merged_archive name)
  set(out "${CMAKE_CURRENT_BINARY_DIR}/lib${name}.a")
  set(script "create ${out}\n")
  foreach(t IN LISTS ARGN)
    string(APPEND script "addlib $<TARGET_FILE:${t}>\n")
  endforeach()
  string(APPEND script "save\nend\n")
  file(GENERATE OUTPUT "${CMAKE_CURRENT_BINARY_DIR}/${name}.mri" CONTENT "${script}")
  set(deps)
  foreach(t IN LISTS ARGN)
    list(APPEND deps "$<TARGET_FILE:${t}>")
  endforeach()
  add_custom_command(OUTPUT "${out}"
    COMMAND ${CMAKE_COMMAND} -E rm -f "${out}"
    COMMAND ${CMAKE_AR} -M < "${CMAKE_CURRENT_BINARY_DIR}/${name}.mri"
    DEPENDS ${ARGN} ${deps}
    COMMENT "merging lib${name}.a"
    VERBATIM)
  add_custom_target(${name}_archive ALL DEPENDS "${out}")
  install(FILES "${out}" DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT dev)
endfunction()
himm_merged_archive(himm_client ${internal})
himm_merged_archive(himm_agent himm_agent)

install(TARGETS himm_client_shared himm_agent_shared EXPORT himmTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT dev)
install(EXPORT himmTargets NAMESPACE himm:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/himm
        COMPONENT dev)

# The public headers, and only they (docs/sdk.md lists them): the client, the agent, the
# domain model they speak (types, service DTOs, Status/Result, Clock, labels, the occupancy
# map), the recorded-episode reader and the DDS option structs. The rest of himm/common
# (codecs, validation, files, processes, metrics) stays private, and so does Fast DDS's side
# of the edge (himm/wire/dds.h). PublicHeaders.sdk checks that each stands alone and that
# they include nothing outside the set.
set(HIMM_SDK_HEADERS
    client/include/himm/client/client.h
    client/include/himm/client/rule_validation.h
    client/agent/include/himm/agent/agent.h
    client/agent/include/himm/agent/robot.h
    common/include/himm/common/clock.h
    common/include/himm/common/episode_format.h
    common/include/himm/common/field_count.h
    common/include/himm/common/labels.h
    common/include/himm/common/occupancy_map.h
    common/include/himm/common/raw_image.h
    common/include/himm/common/service_types.h
    common/include/himm/common/status.h
    common/include/himm/common/types.h
    common/include/himm/common/wire_fields.h
    idl/include/himm/wire/dds_options.h
    CACHE INTERNAL "the SDK's installed headers, relative to the source tree")
foreach(header IN LISTS HIMM_SDK_HEADERS)
  string(REGEX REPLACE "^.*/include/(himm/[^/]+)/[^/]+$" "\\1" dir "${header}")
  install(FILES ${PROJECT_SOURCE_DIR}/${header}
          DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/${dir} COMPONENT dev)
endforeach()

include(CMakePackageConfigHelpers)
configure_package_config_file(himmConfig.cmake.in "${CMAKE_CURRENT_BINARY_DIR}/himmConfig.cmake"
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/himm
  PATH_VARS CMAKE_INSTALL_LIBDIR CMAKE_INSTALL_INCLUDEDIR)
write_basic_package_version_file("${CMAKE_CURRENT_BINARY_DIR}/himmConfigVersion.cmake"
  COMPATIBILITY SameMinorVersion)
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/himmConfig.cmake"
              "${CMAKE_CURRENT_BINARY_DIR}/himmConfigVersion.cmake"
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/himm COMPONENT dev)

get_target_property(eigen_include Eigen3::Eigen INTERFACE_INCLUDE_DIRECTORIES)
configure_file(himm-client.pc.in "${CMAKE_CURRENT_BINARY_DIR}/himm-client.pc" @ONLY)
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/himm-client.pc"
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig COMPONENT dev)
