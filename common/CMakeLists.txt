# himm_proto: protobuf records stored in SQLite blobs.
add_library(himm_proto STATIC proto/himm_store.proto)
protobuf_generate(TARGET himm_proto LANGUAGE cpp
                  IMPORT_DIRS "${CMAKE_CURRENT_SOURCE_DIR}/proto"
                  PROTOC_OUT_DIR "${CMAKE_CURRENT_BINARY_DIR}")
target_include_directories(himm_proto PUBLIC "${CMAKE_CURRENT_BINARY_DIR}")
target_link_libraries(himm_proto PUBLIC protobuf::libprotobuf)
set_target_properties(himm_proto PROPERTIES POSITION_INDEPENDENT_CODE ON)
add_library(himm::proto ALIAS himm_proto)

# himm_common: domain model, Status, codecs, validation, the recorded-episode format.
add_library(himm_common STATIC
  src/camera.cc
  src/child_process.cc
  src/clock.cc
  src/depth_png.cc
  src/digest.cc
  src/durable_file.cc
  src/episode_format.cc
  src/grid_path.cc
  src/image_codec.cc
  src/json_codec.cc
  src/logging.cc
  src/occupancy_grid.cc
  src/occupancy_map.cc
  src/status.cc
  src/health.cc
  src/text.cc
  src/labels.cc
  src/types.cc
  src/validation.cc)
target_include_directories(himm_common PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(himm_common
  PUBLIC Eigen3::Eigen opencv_core nlohmann_json::nlohmann_json
  PRIVATE opencv_imgcodecs opencv_imgproc himm_proto spdlog::spdlog PkgConfig::DEFLATE)
set_target_properties(himm_common PROPERTIES POSITION_INDEPENDENT_CODE ON)
add_library(himm::common ALIAS himm_common)
