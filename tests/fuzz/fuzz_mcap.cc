// libFuzzer target: himm's MCAP reader. Each input is written as an .mcap file and read as a
// bag to its end, each standard message decoded (read_bag.h): records, chunks (uncompressed,
// LZ4, Zstandard), CRCs, the summary and files cut short, all of it hostile.

#include "himm/bridge/mcap.h"
#include "read_bag.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  himm::fuzz::ReadBag(data, size, ".mcap",
                      [](const std::string& path, const himm::bridge::BagOptions& options) {
                        return himm::bridge::mcap::OpenFiles({path}, options);
                      });
  return 0;
}
