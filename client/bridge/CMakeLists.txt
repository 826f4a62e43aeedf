# himm_bridge: what a ROS 2 robot's standard topics and bags become in himm: the /tf buffer,
# the standard messages' decoders, the keyframe pipeline (himm-recorder, himmctl import-bag).
add_library(himm_bridge STATIC bag.cc bag_import.cc camera_feed.cc depth_registration.cc
  episode_bag.cc feed_config.cc keyframes.cc mcap_reader.cc mcap_writer.cc ros_messages.cc
  transform_buffer.cc)
target_include_directories(himm_bridge PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(himm_bridge PUBLIC himm_common himm_wire_options himm_reasoning
  PRIVATE himm_wire opencv_core SQLite::SQLite3 yaml-cpp PkgConfig::DEFLATE PkgConfig::LZ4
    PkgConfig::ZSTD)
set_target_properties(himm_bridge PROPERTIES POSITION_INDEPENDENT_CODE ON)
