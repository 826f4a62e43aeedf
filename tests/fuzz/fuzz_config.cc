// libFuzzer target: himmd's YAML configuration parser (ParseConfig), as a file or --set
// override would feed it. Bad input must give an error, never a crash or an exception.

#include <cstdint>
#include <string>

#include "himm/server/config.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  (void)himm::server::ParseConfig(text);
  himm::server::ServerConfig config;
  (void)himm::server::ApplyOverride(config, text);
  return 0;
}
