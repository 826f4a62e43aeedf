# Compiles one snippet of tests/data/thread_safety with clang's thread-safety analysis as an
# error and checks the verdict: EXPECT=pass compiles cleanly, EXPECT=fail is refused by the
# analysis itself (another error does not count).
#   cmake -DCLANG=clang++-14 -DINCLUDE=<common/include> -DSOURCE=<file> -DEXPECT=pass|fail -P ...
execute_process(
  COMMAND ${CLANG} -std=c++20 -fsyntax-only -Wall -Wextra -Wthread-safety
          -Werror=thread-safety -I${INCLUDE} ${SOURCE}
  RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE out)
if(EXPECT STREQUAL "pass")
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "${SOURCE} should compile under -Wthread-safety -Werror:\n${out}")
  endif()
elseif(rc EQUAL 0)
  message(FATAL_ERROR "${SOURCE} compiled; the analysis should have refused it")
elseif(NOT out MATCHES "-Werror,-Wthread-safety")
  message(FATAL_ERROR "${SOURCE} failed, but not by the thread-safety analysis:\n${out}")
else()
  string(REGEX MATCH "error: [^\n]*" first "${out}")
  message(STATUS "refused as it should be: ${first}")
endif()
