// himm-bench-import: how fast a ROS 2 bag becomes keyframe observations (himmctl import-bag's
// reading side, bridge::ImportBag with nothing stored), against reading the bag's messages
// alone in the same run, and against the recording's own duration.
//
// It writes a rosbag2 bag (SQLite, or MCAP with --storage mcap) of a robot moving at 0.5 m/s
// for --seconds: VGA colour as JPEG (CompressedImage, as image_transport's compressed topic
// carries it) and aligned 16-bit depth (Image) at 30 fps, /tf at 100 Hz, /tf_static and
// camera_info; then times, three times each, (a) reading every message of the bag (OpenBag,
// Next) and (b) the import.
//
// Usage: himm-bench-import [--seconds S] [--storage sqlite3|mcap] [--compression
//        zstd|lz4|none] [--workdir DIR] [--json]

#include <CLI/CLI.hpp>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>

#include "bench_util.h"
#include "himm/bridge/bag.h"
#include "himm/bridge/bag_import.h"
#include "himm/bridge/mcap.h"
#include "vga_bag.h"

int main(int argc, char** argv) {
  using namespace himm;
  CLI::App app("himm-bench-import: a ROS 2 bag into keyframe observations, against its bytes");
  double seconds = 20;
  std::string workdir = "/tmp/himm-bench-import";
  std::string storage = "sqlite3", compression = "zstd";
  bool json_out = false;
  app.add_option("--seconds", seconds, "Length of the recording")->check(CLI::Range(1.0, 600.0));
  app.add_option("--storage", storage, "The bag's storage: sqlite3 or mcap")
      ->check(CLI::IsMember({"sqlite3", "mcap"}));
  app.add_option("--compression", compression, "mcap: chunk compression (zstd, lz4, none)")
      ->check(CLI::IsMember({"zstd", "lz4", "none"}));
  app.add_option("--workdir", workdir, "Where the bag is written");
  app.add_flag("--json", json_out, "JSON alone on stdout");
  CLI11_PARSE(app, argc, argv);
  std::filesystem::create_directories(workdir);
  const std::string file = workdir + (storage == "mcap" ? "/vga.mcap" : "/vga.db3");
  std::fprintf(stderr, "writing a %.0f s VGA RGB-D bag (%s) ...\n", seconds, storage.c_str());
  std::filesystem::remove(file);
  bench::VgaRecording rec;
  {
    std::unique_ptr<bench::BagSink> sink =
        storage == "mcap" ? bench::McapBag(file, *bridge::mcap::ParseCompression(compression))
                          : bench::Db3Bag(file);
    rec = bench::WriteVgaRecording(*sink, seconds);
  }

  bridge::FeedOptions options;
  options.topics.colour = "/camera/color/image_raw/compressed";
  double best_read = 1e30, best_import = 1e30;
  uint64_t keyframes = 0, messages = 0;
  for (int run = 0; run < 3; ++run) {
    int64_t t0 = SystemClock().MonotonicNs();
    auto bag = bridge::OpenBag(file);
    if (!bag.ok()) {
      std::fprintf(stderr, "%s\n", bag.status().ToString().c_str());
      return 1;
    }
    bridge::BagMessage m;
    messages = 0;
    while (true) {
      auto more = (*bag)->Next(&m);
      if (!more.ok() || !*more) break;
      ++messages;
    }
    best_read = std::min(best_read, bench::Seconds(SystemClock().MonotonicNs() - t0));
    t0 = SystemClock().MonotonicNs();
    auto report = bridge::ImportBag(file, options, [](Observation) { return Status::Ok(); });
    if (!report.ok()) {
      std::fprintf(stderr, "%s\n", report.status().ToString().c_str());
      return 1;
    }
    keyframes = report->observations;
    best_import = std::min(best_import, bench::Seconds(SystemClock().MonotonicNs() - t0));
  }
  const double frames_per_s = 2.0 * rec.frames / best_import;
  const double real_time = seconds / best_import;
  nlohmann::json j = {{"seconds_recorded", seconds},
                      {"storage", storage},
                      {"compression", storage == "mcap" ? compression : ""},
                      {"file_bytes", std::filesystem::file_size(file)},
                      {"frames", 2 * rec.frames},
                      {"messages", messages},
                      {"bag_bytes", rec.bytes},
                      {"read_s", best_read},
                      {"import_s", best_import},
                      {"import_over_read", best_import / best_read},
                      {"frames_per_s", frames_per_s},
                      {"keyframes", keyframes},
                      {"keyframes_per_s", static_cast<double>(keyframes) / best_import},
                      {"times_real_time", real_time}};
  if (json_out) {
    std::printf("%s\n", j.dump(2).c_str());
  } else {
    std::printf(
        "%.0f s VGA RGB-D bag (%s), %d colour + %d depth frames, %.1f MB in messages, "
        "%.1f MB on disk, %llu messages\n"
        "read every message      %.3f s (the floor)\n"
        "import (dry)            %.3f s = %.2f x the floor: %.0f frames/s, %llu keyframes "
        "(%.1f/s), %.1f x real time\n",
        seconds, file.c_str() + file.rfind('.') + 1, rec.frames, rec.frames,
        static_cast<double>(rec.bytes) / 1e6,
        static_cast<double>(std::filesystem::file_size(file)) / 1e6,
        static_cast<unsigned long long>(messages), best_read, best_import, best_import / best_read,
        frames_per_s, static_cast<unsigned long long>(keyframes),
        static_cast<double>(keyframes) / best_import, real_time);
  }
  return best_import < best_read ? 1 : 0;  // faster than reading its bytes: measured wrong
}
