// himm-fuzz-seeds DIR: writes the seed corpus of fuzz_requests, three well-formed random
// samples of each request, reply and action sample type (first byte: the type's index, as the
// target reads it), so that fuzzing starts from inputs that reach every field; and requests
// himmd accepts, which reach the target's read-back check: an episode, observations of it
// spanning 70 m (its map rendered at 32 pixels a cell was 28,672 x 30,720), rules, and the
// same with text that is not UTF-8 (ff fe in an instruction, in a rule), which poisoned reads.

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>

#include "../unit/test_util.h"
#include "cdr_samples.h"
#include "himm/wire/actions.h"
#include "himm/wire/services.h"

namespace {

namespace wire = himm::wire;

void WriteSeed(const std::filesystem::path& file, const std::vector<uint8_t>& bytes) {
  std::ofstream out(file, std::ios::binary);
  out.write(reinterpret_cast<const char*>(bytes.data()),
            static_cast<std::streamsize>(bytes.size()));
}

// The target's index of Svc's request: twice its place in AllServices.
template <typename Svc>
uint8_t RequestIndex() {
  size_t at = 0, i = 0;
  std::apply([&](auto... s) { ((std::is_same_v<decltype(s), Svc> ? at = i++ : i++), ...); },
             wire::AllServices{});
  return static_cast<uint8_t>(2 * at);
}

// `query` as a request sample of Svc, named `name` in `dir`.
template <typename Svc>
void WriteRequest(const std::filesystem::path& dir, const std::string& name,
                  const typename Svc::Query& query) {
  static uint64_t request_id = 0;
  typename Svc::Request req;
  req.header().client_id("cl-seed");
  req.header().request_id(++request_id);
  Svc::Encode(query, &req);
  typename Svc::RequestType type;
  auto bytes = himm::testing::EncodeSample(type, req);
  bytes.insert(bytes.begin(), RequestIndex<Svc>());
  WriteSeed(dir / ("readback-" + name), bytes);
}

himm::Rule SeedRule(const std::string& when) {
  himm::Rule r;
  r.key = "check_ready_to_answer";
  r.form = himm::RuleForm::kSituationSuggestion;
  r.when = when;
  r.then = "check that the evidence answers exactly what is asked";
  r.question = "What color is the sofa?";
  return r;
}

void WriteAcceptedSeeds(const std::filesystem::path& dir) {
  using himm::testing::SampleEpisode;
  using himm::testing::SampleObservation;
  WriteRequest<wire::BeginEpisodeService>(dir, "0-begin", SampleEpisode("ep-seed"));
  for (uint32_t step = 0; step < 6; ++step) {
    himm::Observation o = SampleObservation("ep-seed", step);
    o.pose.position = {14.0 * step, step % 2 == 0 ? 0.0 : 40.0, 1.2};
    WriteRequest<wire::IngestObservationService>(dir, "1-ingest-" + std::to_string(step), o);
  }
  WriteRequest<wire::ImportRulesService>(dir, "2-rules", wire::Rules{SeedRule("ready to answer")});
  himm::Episode bad = SampleEpisode("ep-text");
  bad.instruction = "What \xff\xfe color?";
  WriteRequest<wire::BeginEpisodeService>(dir, "3-begin-not-utf8", bad);
  WriteRequest<wire::ImportRulesService>(dir, "3-rules-not-utf8",
                                         wire::Rules{SeedRule("see \xff\xfe sofa")});
  himm::EndEpisodeQuery end;
  end.episode_id = "ep-seed";
  end.outcome.answer = "red";
  WriteRequest<wire::EndEpisodeService>(dir, "4-end", end);
}

}  // namespace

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
      WriteSeed(dir / (std::to_string(pick) + "-" + std::to_string(k)), bytes);
    }
  }
  WriteAcceptedSeeds(dir);
  return 0;
}
