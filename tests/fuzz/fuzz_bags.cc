// libFuzzer target: the rosbag2 SQLite reader. Each input is written as a .db3 file and read
// as a bag to its end (at most 1,000 messages of at most 1 MiB), each message of a standard
// camera or /tf type decoded as himmctl import-bag would. SQLite itself checks the file's
// pages; what is under test is that a hostile bag is an error, never a crash or an
// allocation past the bounds.

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <string>

#include "himm/bridge/bag.h"
#include "himm/bridge/ros_messages.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string path = "/tmp/himm-fuzz-bag-" + std::to_string(::getpid()) + ".db3";
  FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) return 0;
  std::fwrite(data, 1, size, f);
  std::fclose(f);
  auto bag = himm::bridge::OpenBag(path, {.max_message_bytes = 1u << 20});
  if (bag.ok()) {
    himm::bridge::BagMessage m;
    himm::bridge::ImageOptions images;
    images.max_side = 512;
    for (int i = 0; i < 1000; ++i) {
      auto more = (*bag)->Next(&m);
      if (!more.ok() || !*more) break;
      const std::string& type = (*bag)->topics()[m.topic].type;
      if (type == "sensor_msgs/msg/Image") {
        (void)himm::bridge::DecodeImage(m.data, images);
      } else if (type == "sensor_msgs/msg/CompressedImage") {
        (void)himm::bridge::DecodeCompressedImage(m.data, images);
      } else if (type == "sensor_msgs/msg/CameraInfo") {
        (void)himm::bridge::DecodeCameraInfo(m.data);
      } else if (type == "tf2_msgs/msg/TFMessage") {
        (void)himm::bridge::DecodeTfMessage(m.data);
      }
    }
  }
  std::remove(path.c_str());
  return 0;
}
