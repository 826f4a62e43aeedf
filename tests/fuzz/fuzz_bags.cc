// libFuzzer target: the rosbag2 SQLite reader. Each input is written as a .db3 file and read
// as a bag to its end, each standard message decoded (read_bag.h). SQLite itself checks the
// file's pages; what is under test is that a hostile bag is an error, never a crash or an
// allocation past the bounds.

#include "read_bag.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  himm::fuzz::ReadBag(data, size, ".db3", himm::bridge::OpenBag);
  return 0;
}
