# Checks that every public header stands alone without Fast DDS: each is compiled by itself
# (-fsyntax-only) and the files it pulls in (-M) must not include Fast DDS, Fast CDR or the
# generated IDL types. Headers in STRICT must also need nothing beyond the standard library,
# Eigen and himm's own headers (what a robot program linking libhimm_client sees).
#
# With CLOSED=ON, every himm header they pull in must be one of HEADERS too (an installed set
# that needs nothing it does not install).
#
# cmake -DCXX=... -DINCLUDES="dir;..." -DHEADERS="file;..." -DSTRICT="file;..." [-DCLOSED=ON]
#       -P check_headers.cmake
cmake_minimum_required(VERSION 3.25)
set(forbidden "/fastdds/|/fastrtps/|/fastcdr/|/himm_msgs/")
set(strict_forbidden "${forbidden}|/opencv4/|/nlohmann/|/yaml-cpp/|/spdlog/")
set(flags -std=c++20 -Wall -Wextra)
foreach(dir IN LISTS INCLUDES)
  list(APPEND flags "-I${dir}")
endforeach()

set(failures 0)
string(MD5 tag "${HEADERS}")
set(tu "${CMAKE_CURRENT_BINARY_DIR}/check_header_${tag}.cc")
foreach(header IN LISTS HEADERS)
  file(WRITE "${tu}" "#include \"${header}\"\n")
  execute_process(COMMAND "${CXX}" ${flags} -fsyntax-only "${tu}"
                  RESULT_VARIABLE rc ERROR_VARIABLE err OUTPUT_QUIET)
  if(NOT rc EQUAL 0)
    message(SEND_ERROR "${header} does not compile alone:\n${err}")
    math(EXPR failures "${failures} + 1")
    continue()
  endif()
  execute_process(COMMAND "${CXX}" ${flags} -M "${tu}"
                  RESULT_VARIABLE rc OUTPUT_VARIABLE deps ERROR_VARIABLE err)
  set(pattern "${forbidden}")
  if(header IN_LIST STRICT)
    set(pattern "${strict_forbidden}")
  endif()
  string(REGEX MATCHALL "[^ \\\\\n]*(${pattern})[^ \\\\\n]*" bad "${deps}")
  if(CLOSED)
    string(REGEX MATCHALL "[^ \\\\\n]*/include/himm/[^ \\\\\n]*\\.h" used "${deps}")
    foreach(dep IN LISTS used)
      get_filename_component(dep "${dep}" REALPATH)
      if(NOT dep IN_LIST HEADERS AND NOT dep STREQUAL header)
        list(APPEND bad "${dep} (not in the set)")
      endif()
    endforeach()
  endif()
  if(bad)
    list(GET bad 0 first)
    message(SEND_ERROR "${header} needs ${first}")
    math(EXPR failures "${failures} + 1")
  endif()
endforeach()
file(REMOVE "${tu}")
list(LENGTH HEADERS total)
if(failures GREATER 0)
  message(FATAL_ERROR "${failures} of ${total} public headers fail the check")
endif()
message(STATUS "${total} public headers stand alone without Fast DDS")
