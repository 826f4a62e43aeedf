# himm_store: the SQLite store (schema, migrations, group-commit writer).
add_library(himm_store STATIC src/sqlite.cc src/migrations.cc src/sqlite_store.cc)
target_include_directories(himm_store
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(himm_store PUBLIC himm_common PRIVATE himm_proto SQLite::SQLite3 Threads::Threads)
add_library(himm::store ALIAS himm_store)

# himm_server_core: configuration, the memory service, the worker pool and the DDS edge.
add_library(himm_server_core STATIC
  src/config.cc
  src/core.cc
  src/dds_server.cc
  src/decomposition.cc
  src/embedders.cc
  src/mapper.cc
  src/memory_service.cc
  src/remote_embedder.cc
  src/semantic_index.cc
  src/space_embedders.cc
  src/vector_index.cc
  src/worker_pool.cc)
target_include_directories(himm_server_core PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_compile_definitions(himm_server_core PRIVATE HIMM_VERSION="${PROJECT_VERSION}")
target_link_libraries(himm_server_core
  PUBLIC himm_store himm_wire
  PRIVATE yaml-cpp spdlog::spdlog opencv_imgcodecs opencv_imgproc CURL::libcurl
          nlohmann_json::nlohmann_json Threads::Threads)
add_library(himm::server_core ALIAS himm_server_core)
# The scan loop of the exact index wants the full vectoriser.
set_source_files_properties(src/vector_index.cc PROPERTIES COMPILE_OPTIONS "-O3")

add_executable(himmd himmd/main.cc)
target_link_libraries(himmd PRIVATE himm_server_core CLI11::CLI11 spdlog::spdlog)
install(TARGETS himmd RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
