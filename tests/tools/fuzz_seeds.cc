// himm-fuzz-seeds DIR: writes the seed corpus of fuzz_requests, three well-formed random
// samples of each of the 36 request and reply types (first byte: the type's index, as the
// target reads it), so that fuzzing starts from inputs that reach every field.

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>

#include "cdr_samples.h"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: himm-fuzz-seeds DIR\n");
    return 2;
  }
  const std::filesystem::path dir = argv[1];
  std::filesystem::create_directories(dir);
  std::mt19937 rng(1);
  const auto types = himm::testing::AllServiceTypes();
  // AllServiceTypes lists the requests first, then the replies; fuzz_requests interleaves.
  const size_t services = types.size() / 2;
  for (size_t t = 0; t < types.size(); ++t) {
    const auto* schema = himm::wire::FindCdrStruct(types[t]->getName());
    if (schema == nullptr) return 1;
    const auto pick = static_cast<uint8_t>(t < services ? 2 * t : 2 * (t - services) + 1);
    for (int k = 0; k < 3; ++k) {
      auto bytes = himm::testing::RandomCdr(*schema, rng, true, static_cast<uint32_t>(k));
      bytes.insert(bytes.begin(), pick);
      std::ofstream out(dir / (std::to_string(pick) + "-" + std::to_string(k)), std::ios::binary);
      out.write(reinterpret_cast<const char*>(bytes.data()),
                static_cast<std::streamsize>(bytes.size()));
    }
  }
  return 0;
}
