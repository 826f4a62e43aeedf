// himm-fuzz-seeds DIR: writes the seed corpus of fuzz_requests, three well-formed random
// samples of each request, reply and action sample type (first byte: the type's index, as the
// target reads it), so that fuzzing starts from inputs that reach every field.

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>

#include "cdr_samples.h"
#include "himm/wire/actions.h"
#include "himm/wire/services.h"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: himm-fuzz-seeds DIR\n");
    return 2;
  }
  const std::filesystem::path dir = argv[1];
  std::filesystem::create_directories(dir);
  std::mt19937 rng(1);
  const auto types = himm::testing::AllServiceTypes();
  // AllServiceTypes lists the services' requests, then their replies, then each of the five
  // action samples for every action, then cancel request, reply and status;
  // fuzz_requests takes a service's request and reply together, and an action's five.
  constexpr size_t services = std::tuple_size_v<himm::wire::AllServices>;
  constexpr size_t actions = std::tuple_size_v<himm::wire::AllActions>;
  auto index = [&](size_t t) -> size_t {
    if (t < services) return 2 * t;
    if (t < 2 * services) return 2 * (t - services) + 1;
    const size_t u = t - 2 * services;
    if (u < 5 * actions) return 2 * services + 5 * (u % actions) + u / actions;
    return 2 * services + u;
  };
  for (size_t t = 0; t < types.size(); ++t) {
    const auto* schema = himm::wire::FindCdrStruct(types[t]->getName());
    if (schema == nullptr) return 1;
    const auto pick = static_cast<uint8_t>(index(t));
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
