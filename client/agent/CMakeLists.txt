# himm_agent: the agent library (meta memory: cognitive states over the memory services).
add_library(himm_agent STATIC src/agent.cc src/objects.cc src/planner.cc src/rule_policy.cc
                              src/states.cc src/task_run.cc src/text.cc)
target_include_directories(himm_agent PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_include_directories(himm_agent PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(himm_agent PUBLIC himm_client himm_common opencv_core PRIVATE opencv_imgproc)
