#pragma once

// What the bag fuzz targets do with each input: write it as a file, open it as a bag, read
// it to its end (at most 1,000 messages of at most 1 MiB, chunks of at most 4 MiB) and decode
// each message of a standard camera or /tf type as himmctl import-bag would.

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <functional>
#include <string>

#include "himm/bridge/bag.h"
#include "himm/bridge/ros_messages.h"

namespace himm::fuzz {

using BagOpener = std::function<Result<std::unique_ptr<bridge::BagReader>>(
    const std::string& path, const bridge::BagOptions& options)>;

inline void ReadBag(const uint8_t* data, size_t size, const std::string& suffix,
                    const BagOpener& open) {
  static const std::string path = "/tmp/himm-fuzz-bag-" + std::to_string(::getpid()) + suffix;
  FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) return;
  std::fwrite(data, 1, size, f);
  std::fclose(f);
  auto bag = open(path, {.max_message_bytes = 1u << 20, .max_chunk_bytes = 4u << 20});
  if (bag.ok()) {
    bridge::BagMessage m;
    bridge::ImageOptions images;
    images.max_side = 512;
    for (int i = 0; i < 1000; ++i) {
      auto more = (*bag)->Next(&m);
      if (!more.ok() || !*more) break;
      const std::string& type = (*bag)->topics()[m.topic].type;
      if (type == bridge::ros_type::kImage) {
        (void)bridge::DecodeImage(m.data, images);
      } else if (type == bridge::ros_type::kCompressedImage) {
        (void)bridge::DecodeCompressedImage(m.data, images);
      } else if (type == bridge::ros_type::kCameraInfo) {
        (void)bridge::DecodeCameraInfo(m.data);
      } else if (type == bridge::ros_type::kTfMessage) {
        (void)bridge::DecodeTfMessage(m.data);
      }
    }
    (void)(*bag)->cut_short();
  }
  std::remove(path.c_str());
}

}  // namespace himm::fuzz
