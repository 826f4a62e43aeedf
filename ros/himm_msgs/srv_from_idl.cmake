# Writes one ROS 2 .srv file per service of the himm IDL: for every struct <Name>_Request
# in IDL_DIR/srv/*.idl with its <Name>_Response, OUT_DIR/<Name>.srv holds the request's
# fields, "---" and the response's, in the IDL's order and with the IDL's types as the ROS 2
# interface language writes them. The IDL is the one description of a service's fields;
# the .srv files are never written by hand.
#
# It reads the subset of IDL himm uses (docs/protocol.md): structs of primitive, string,
# struct and sequence<T[, N]> fields, comments, preprocessor lines; a field it cannot read
# stops it with the struct's name.
#
# As a script:  cmake -DIDL_DIR=<idl/himm_msgs> -DOUT_DIR=<dir> -P srv_from_idl.cmake
# From CMake:   include(srv_from_idl.cmake) then himm_srv_from_idl(<idl dir> <out dir> <var>),
#               which sets <var> to the written files' names (<Name>.srv).

# The ROS 2 spelling of an IDL type, or "" for a type it cannot write.
function(himm_ros_type idl_type out)
  set(primitives string string boolean bool int8 int8 uint8 uint8 int32 int32 uint32 uint32
                 int64 int64 uint64 uint64 float float32 double float64)
  string(STRIP "${idl_type}" idl_type)
  # sequence<T, N> is T[<=N]; sequence<T> is T[].
  if(idl_type MATCHES "^sequence<(.+)>$")
    set(element "${CMAKE_MATCH_1}")
    set(suffix "[]")
    if(element MATCHES "^(.+),[ ]*([0-9]+)$")
      set(element "${CMAKE_MATCH_1}")
      set(suffix "[<=${CMAKE_MATCH_2}]")
    endif()
    himm_ros_type("${element}" element)
    if(element)
      set(${out} "${element}${suffix}" PARENT_SCOPE)
    else()
      set(${out} "" PARENT_SCOPE)
    endif()
    return()
  endif()
  list(FIND primitives "${idl_type}" at)
  if(at GREATER_EQUAL 0 AND NOT at MATCHES "[13579]$")
    math(EXPR ros_at "${at} + 1")
    list(GET primitives ${ros_at} ros)
    set(${out} "${ros}" PARENT_SCOPE)
    return()
  endif()
  if(NOT idl_type MATCHES "^[A-Za-z_][A-Za-z0-9_:]*$")
    set(${out} "" PARENT_SCOPE)
    return()
  endif()
  string(REGEX REPLACE "^.*::" "" idl_type "${idl_type}")
  set(${out} "${idl_type}" PARENT_SCOPE)
endfunction()

# The fields of a struct body (each ending in '@') as .srv lines ("type name\n" each).
function(himm_ros_fields struct body out)
  set(lines "")
  string(REGEX MATCHALL "[^@]+@" fields "${body}")
  foreach(field IN LISTS fields)
    string(STRIP "${field}" field)
    if(NOT field MATCHES "^(.*[^ ])[ ]+([A-Za-z_][A-Za-z0-9_]*)@$")
      message(FATAL_ERROR "srv_from_idl: ${struct}: cannot read the field '${field}'")
    endif()
    set(name "${CMAKE_MATCH_2}")
    set(idl_type "${CMAKE_MATCH_1}")
    himm_ros_type("${idl_type}" type)
    if(NOT type)
      message(FATAL_ERROR "srv_from_idl: ${struct}.${name}: cannot write the IDL type "
                          "'${idl_type}' for ROS 2")
    endif()
    string(APPEND lines "${type} ${name}\n")
  endforeach()
  set(${out} "${lines}" PARENT_SCOPE)
endfunction()

function(himm_srv_from_idl idl_dir out_dir written)
  file(GLOB idl_files "${idl_dir}/srv/*.idl")
  if(NOT idl_files)
    message(FATAL_ERROR "srv_from_idl: no IDL files in ${idl_dir}/srv")
  endif()
  set(bodies "")
  set(names "")
  foreach(idl IN LISTS idl_files)
    file(READ "${idl}" text)
    string(REGEX REPLACE "//[^\n]*" "" text "${text}")
    string(REGEX REPLACE "#[^\n]*" "" text "${text}")
    string(REPLACE "\n" " " text "${text}")
    # A CMake list splits at ';': fields end at '@' here, a character IDL does not use.
    string(REPLACE ";" "@" text "${text}")
    string(REGEX MATCHALL "struct[ ]+[A-Za-z0-9_]+[ ]*{[^}]*}" structs "${text}")
    foreach(s IN LISTS structs)
      string(REGEX MATCH "struct[ ]+([A-Za-z0-9_]+)[ ]*{([^}]*)}" _ "${s}")
      set(struct "${CMAKE_MATCH_1}")
      himm_ros_fields("${struct}" "${CMAKE_MATCH_2}" lines)
      set("fields_${struct}" "${lines}")
      if(struct MATCHES "^(.+)_Request$")
        list(APPEND names "${CMAKE_MATCH_1}")
      endif()
    endforeach()
  endforeach()
  file(MAKE_DIRECTORY "${out_dir}")
  set(files "")
  foreach(name IN LISTS names)
    if(NOT DEFINED "fields_${name}_Response")
      message(FATAL_ERROR "srv_from_idl: ${name}_Request has no ${name}_Response")
    endif()
    set(srv "${fields_${name}_Request}---\n${fields_${name}_Response}")
    # Rewritten only when it changes, so that the ROS build does not redo its generators.
    set(path "${out_dir}/${name}.srv")
    set(old "")
    if(EXISTS "${path}")
      file(READ "${path}" old)
    endif()
    if(NOT old STREQUAL srv)
      file(WRITE "${path}" "${srv}")
    endif()
    list(APPEND files "${name}.srv")
  endforeach()
  set(${written} "${files}" PARENT_SCOPE)
endfunction()

if(CMAKE_SCRIPT_MODE_FILE AND CMAKE_SCRIPT_MODE_FILE STREQUAL CMAKE_CURRENT_LIST_FILE)
  if(NOT IDL_DIR OR NOT OUT_DIR)
    message(FATAL_ERROR "usage: cmake -DIDL_DIR=<idl/himm_msgs> -DOUT_DIR=<dir> -P "
                        "srv_from_idl.cmake")
  endif()
  himm_srv_from_idl("${IDL_DIR}" "${OUT_DIR}" files)
endif()
