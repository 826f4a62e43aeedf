# himm_bench_support: what the DDS benchmarks share: the recorded-episode workload and the raw
# Fast DDS echo that himm's calls are measured against (its type generated from bench/idl).
himm_generate_idl(TARGET himm_bench_echo_idl
  INCLUDE_DIR "${CMAKE_CURRENT_SOURCE_DIR}/idl"
  FILES idl/Echo.idl)
add_library(himm_bench_support STATIC workload.cc raw_echo.cc)
# Its Impls hold types of its anonymous namespace (see himm_dds_edge).
set_source_files_properties(raw_echo.cc PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)
target_include_directories(himm_bench_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(himm_bench_support PUBLIC himm_wire himm_common CLI11::CLI11
                      PRIVATE himm_bench_echo_idl)

add_executable(himm-bench-service service_bench.cc)
target_compile_definitions(himm-bench-service PRIVATE
  HIMMD_BIN="$<TARGET_FILE:himmd>"
  MAKE_EPISODE_BIN="$<TARGET_FILE:himm-make-episode>"
  HIMM_KEYSTORE_TOOL="${HIMM_KEYSTORE_TOOL}")
target_link_libraries(himm-bench-service PRIVATE
  himm_bench_support himm_client himm_server_core himm_sim CLI11::CLI11 nlohmann_json::nlohmann_json Threads::Threads)
add_dependencies(himm-bench-service himmd himm-make-episode himm_roles)

add_executable(himm-bench-link link_bench.cc)
target_compile_definitions(himm-bench-link PRIVATE
  HIMMD_BIN="$<TARGET_FILE:himmd>"
  MAKE_EPISODE_BIN="$<TARGET_FILE:himm-make-episode>"
  HIMM_TESTBED_TOOL="${PROJECT_SOURCE_DIR}/deploy/himm-testbed")
target_link_libraries(himm-bench-link PRIVATE
  himm_bench_support himm_client himm_sim CLI11::CLI11 nlohmann_json::nlohmann_json Threads::Threads)
add_dependencies(himm-bench-link himmd himm-make-episode)

# The memory floor every scan bench is held to (read_floor.h).
add_library(himm_bench_floor STATIC read_floor.cc)
set_source_files_properties(read_floor.cc PROPERTIES COMPILE_OPTIONS "-O3")
target_include_directories(himm_bench_floor PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(himm_bench_floor PUBLIC himm_common)

add_executable(himm-bench-index index_bench.cc)
set_source_files_properties(index_bench.cc PROPERTIES COMPILE_OPTIONS "-O3")
target_link_libraries(himm-bench-index PRIVATE himm_bench_floor himm_server_core CLI11::CLI11
                      nlohmann_json::nlohmann_json)
# FAISS's HNSW beside himm's, where Debian's libfaiss-dev is installed (deploy/install-deps.sh
# installs it; nothing but this bench links it).
find_package(OpenMP QUIET)
find_package(faiss CONFIG QUIET)
if(faiss_FOUND AND OpenMP_CXX_FOUND)
  target_sources(himm-bench-index PRIVATE faiss_hnsw.cc)
  target_compile_definitions(himm-bench-index PRIVATE HIMM_BENCH_FAISS)
  target_link_libraries(himm-bench-index PRIVATE faiss OpenMP::OpenMP_CXX)
else()
  message(STATUS "himm-bench-index: libfaiss-dev not found, the bench runs without FAISS")
endif()

add_executable(himm-bench-recall recall_bench.cc)
target_compile_definitions(himm-bench-recall PRIVATE HIMMD_BIN="$<TARGET_FILE:himmd>")
target_link_libraries(himm-bench-recall PRIVATE
  himm_bench_support himm_client himm_server_core CLI11::CLI11 nlohmann_json::nlohmann_json Threads::Threads)
add_dependencies(himm-bench-recall himmd)

add_executable(himm-bench-ablation ablation_bench.cc)
target_compile_definitions(himm-bench-ablation PRIVATE
  HIMMD_BIN="$<TARGET_FILE:himmd>" HIMM_SIM_BIN="$<TARGET_FILE:himm-sim>")
target_link_libraries(himm-bench-ablation PRIVATE
  himm_sim himm_client CLI11::CLI11 opencv_imgcodecs opencv_imgproc Threads::Threads)
add_dependencies(himm-bench-ablation himmd himm-sim)

# Real-benchmark scoring: OpenEQA LLM-Match (an OpenAI-compatible judge) and GOAT-Bench.
add_library(himm_scoring STATIC scoring.cc)
target_include_directories(himm_scoring PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(himm_scoring PUBLIC himm_reasoning nlohmann_json::nlohmann_json)
add_executable(himm-score score_main.cc)
target_link_libraries(himm-score PRIVATE himm_scoring CLI11::CLI11)

# Crash cycles: kill -9 at random moments under write load, restart, check durability.
add_executable(himm-crash-cycles crash_cycles.cc)
target_compile_definitions(himm-crash-cycles PRIVATE HIMMD_BIN="$<TARGET_FILE:himmd>")
target_link_libraries(himm-crash-cycles PRIVATE
  himm_client himm_common CLI11::CLI11 nlohmann_json::nlohmann_json opencv_core Threads::Threads)
add_dependencies(himm-crash-cycles himmd)

# Fleet load: robot processes ingesting and recalling on one himmd.
add_executable(himm-bench-fleet fleet_bench.cc)
target_compile_definitions(himm-bench-fleet PRIVATE
  HIMMD_BIN="$<TARGET_FILE:himmd>" MAKE_EPISODE_BIN="$<TARGET_FILE:himm-make-episode>")
target_link_libraries(himm-bench-fleet PRIVATE
  himm_bench_support himm_client himm_sim CLI11::CLI11 nlohmann_json::nlohmann_json
  opencv_imgcodecs opencv_imgproc Threads::Threads)
add_dependencies(himm-bench-fleet himmd himm-make-episode)
# Its own checks at a small size, as a test: robot processes whose every acknowledged
# observation is stored once and whose every call is answered once (exit code 0).
add_test(NAME FleetBenchTest.ThreeRobotProcessesLoseAndRepeatNothing
         COMMAND himm-bench-fleet --robots 3 --duration 10 --json)
set_tests_properties(FleetBenchTest.ThreeRobotProcessesLoseAndRepeatNothing
                     PROPERTIES LABELS integration TIMEOUT 300)

# A ROS 2 bag into keyframe observations (himmctl import-bag's reading side) against reading
# the bag's messages alone (docs/benchmarks.md).
add_library(himm_bench_vga_bag STATIC vga_bag.cc)
target_include_directories(himm_bench_vga_bag PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(himm_bench_vga_bag PUBLIC himm_bridge PRIVATE himm_wire SQLite::SQLite3
  opencv_imgcodecs opencv_imgproc)
add_executable(himm-bench-import import_bag_bench.cc)
target_link_libraries(himm-bench-import PRIVATE himm_bench_vga_bag himm_bridge himm_wire
  CLI11::CLI11 nlohmann_json::nlohmann_json)

# himm-recorder's CPU on a live 30 fps VGA stream, against taking the samples alone.
add_executable(himm-bench-recorder recorder_bench.cc)
target_compile_definitions(himm-bench-recorder PRIVATE
  HIMMD_BIN="$<TARGET_FILE:himmd>"
  HIMM_RECORDER_BIN="$<TARGET_FILE:himm-recorder>"
  BAG_PLAY_BIN="$<TARGET_FILE:himm-bag-play>")
target_link_libraries(himm-bench-recorder PRIVATE himm_bench_vga_bag himm_recorder himm_client
  himm_wire himm_common CLI11::CLI11 nlohmann_json::nlohmann_json)
add_dependencies(himm-bench-recorder himmd himm-recorder himm-bag-play)
