# himm_generate_idl(TARGET <name> FILES <idl>... [INCLUDE_DIR <dir>])
#
# Runs fastddsgen at build time on the given IDL files (ROS 2 type naming, case-sensitive
# identifiers, no TypeObject code) and builds the generated sources into a static library
# <name>. Nothing generated is committed: the output lives in the build tree.
function(himm_generate_idl)
  cmake_parse_arguments(ARG "" "TARGET;INCLUDE_DIR" "FILES" ${ARGN})
  find_program(FASTDDSGEN fastddsgen REQUIRED)
  set(out_root "${CMAKE_CURRENT_BINARY_DIR}/generated")
  set(sources)
  set(all_idl)
  foreach(idl IN LISTS ARG_FILES)
    list(APPEND all_idl "${CMAKE_CURRENT_SOURCE_DIR}/${idl}")
  endforeach()
  foreach(idl IN LISTS ARG_FILES)
    get_filename_component(name "${idl}" NAME_WE)
    get_filename_component(rel_dir "${idl}" DIRECTORY)
    file(RELATIVE_PATH rel_dir "${ARG_INCLUDE_DIR}" "${CMAKE_CURRENT_SOURCE_DIR}/${rel_dir}")
    set(out_dir "${out_root}/${rel_dir}")
    set(outputs "${out_dir}/${name}.cxx" "${out_dir}/${name}.h"
                "${out_dir}/${name}PubSubTypes.cxx" "${out_dir}/${name}PubSubTypes.h")
    add_custom_command(
      OUTPUT ${outputs}
      COMMAND ${CMAKE_COMMAND} -E make_directory "${out_dir}"
      COMMAND ${FASTDDSGEN} -replace -typeros2 -cs -I "${ARG_INCLUDE_DIR}" -d "${out_dir}"
              "${CMAKE_CURRENT_SOURCE_DIR}/${idl}" > "${out_dir}/${name}.log"
      DEPENDS ${all_idl}
      COMMENT "fastddsgen ${idl}"
      VERBATIM)
    list(APPEND sources "${out_dir}/${name}.cxx" "${out_dir}/${name}PubSubTypes.cxx")
  endforeach()
  add_library(${ARG_TARGET} STATIC ${sources})
  # Generated code is not ours to warn about.
  set_source_files_properties(${sources} PROPERTIES COMPILE_OPTIONS "-w")
  set_target_properties(${ARG_TARGET} PROPERTIES POSITION_INDEPENDENT_CODE ON)
  target_include_directories(${ARG_TARGET} PUBLIC "${out_root}" "${out_root}/himm_msgs/msg")
  target_link_libraries(${ARG_TARGET} PUBLIC fastrtps fastcdr)
endfunction()
