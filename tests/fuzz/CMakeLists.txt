# libFuzzer targets (clang only): every request and reply decoder, the image decoders, the
# episode.json reader, the YAML configuration, the model-reply parsers, the standard ROS 2
# messages' decoders, the rosbag2 SQLite reader and the MCAP reader. Seed corpora live
# in corpus/<target>/; `bash tests/fuzz/run.sh` runs them all (see docs/robustness.md).
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "HIMM_BUILD_FUZZERS needs clang (cmake --preset fuzz)")
endif()

function(himm_fuzzer name)
  add_executable(${name} ${name}.cc)
  target_link_libraries(${name} PRIVATE ${ARGN})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
endfunction()

himm_fuzzer(fuzz_requests himm_wire himm_server_core nlohmann_json::nlohmann_json)
himm_fuzzer(fuzz_images himm_common)
himm_fuzzer(fuzz_episode_json himm_common)
himm_fuzzer(fuzz_config himm_server_core)
himm_fuzzer(fuzz_model_replies himm_server_core)
himm_fuzzer(fuzz_ros_messages himm_bridge)
himm_fuzzer(fuzz_bags himm_bridge)
himm_fuzzer(fuzz_mcap himm_bridge)
add_custom_target(himm_fuzzers DEPENDS fuzz_requests fuzz_images fuzz_episode_json fuzz_config
                                       fuzz_model_replies fuzz_ros_messages fuzz_bags
                                       fuzz_mcap)
