// libFuzzer target: the recorded-episode reader himmctl ingest uses. The input is written
// as episode.json into a private directory that also holds a small JPEG, PNG and depth PNG
// (rgb.jpg, rgb.png, depth.png) for steps to point at; every step is then loaded.

#include <unistd.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>

#include "himm/common/episode_format.h"
#include "himm/common/image_codec.h"

namespace {

namespace fs = std::filesystem;

void Write(const fs::path& path, const std::vector<uint8_t>& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(bytes.data()),
            static_cast<std::streamsize>(bytes.size()));
}

const fs::path& Dir() {
  static const fs::path dir = [] {
    fs::path d = fs::temp_directory_path() / ("himm-fuzz-episode-" + std::to_string(getpid()));
    fs::create_directories(d);
    const cv::Mat bgr(48, 64, CV_8UC3, cv::Scalar(40, 80, 120));
    Write(d / "rgb.jpg", himm::EncodeRgb(bgr, himm::ImageEncoding::kJpeg)->data);
    Write(d / "rgb.png", himm::EncodeRgb(bgr, himm::ImageEncoding::kPng)->data);
    const cv::Mat depth(48, 64, CV_32FC1, cv::Scalar(1.5f));
    Write(d / "depth.png", himm::EncodeDepth(depth, himm::ImageEncoding::kPng16Mm)->data);
    fs::create_directories(d / "a_directory.png");
    return d;
  }();
  return dir;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  Write(Dir() / "episode.json", std::vector<uint8_t>(data, data + size));
  auto reader = himm::EpisodeReader::Open(Dir());
  if (!reader.ok()) return 0;
  const size_t steps = std::min<size_t>((*reader)->step_count(), 16);
  for (size_t i = 0; i < steps; ++i) (void)(*reader)->LoadStep(i);
  return 0;
}
