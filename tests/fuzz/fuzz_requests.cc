// libFuzzer target: every request and reply decoder himmd and libhimm_client use. The
// first byte picks one of the types (each service's request and reply, each action's
// requests, replies and feedback, the cancel service's and the status array) and, for requests,
// whether himmd reads the sample as an rmw_cyclonedds client's (its header taken off first);
// the rest is the serialized sample as it would arrive from DDS. The check plus the generated
// decoding must never crash, throw or allocate out of proportion to the input.
//
// More than survival: a request that writes (begin_episode, end_episode, ingest_observation,
// import_rules) and that himmd would accept is applied to a memory of this process (himmd's
// core over a real SQLite store in a temporary folder), and then all that memory holds must
// read back through every read service, encode as replies the client's CDR check takes, and
// print as strict JSON, as himmctl --json does. A sample that poisons later reads (a rule
// whose text no read can parse, an instruction that makes JSON throw) aborts: a finding.

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <tuple>
#include <type_traits>

#include "himm/common/json_codec.h"
#include "himm/server/core.h"
#include "himm/wire/actions.h"
#include "himm/wire/cdr_check.h"
#include "himm/wire/checked_type.h"
#include "himm/wire/rmw_samples.h"
#include "himm/wire/services.h"

namespace {

namespace wire = himm::wire;
using himm::Code;
using himm::Status;

[[noreturn]] void Finding(const std::string& what) {
  std::fprintf(stderr, "read-back finding: %s\n", what.c_str());
  std::abort();
}

// A read that must work on whatever was accepted: OK, or an answer that says the thing is
// not there or not served (false then).
template <typename T>
bool Readable(const himm::Result<T>& r, const char* what) {
  if (r.ok()) return true;
  const Code c = r.status().code();
  if (c == Code::kNotFound || c == Code::kUnimplemented) return false;
  Finding(std::string(what) + " failed after an accepted write: " + r.status().ToString());
}

// `reply` as himmd sends it, checked as the client checks replies before decoding them.
template <typename Svc>
void Sendable(typename Svc::Reply reply) {
  static typename Svc::ResponseType type;
  typename Svc::Response msg;
  Svc::Encode(std::move(reply), &msg);
  eprosima::fastrtps::rtps::SerializedPayload_t payload(type.getSerializedSizeProvider(&msg)());
  if (!type.serialize(&msg, &payload)) Finding(std::string(Svc::kName) + " reply does not encode");
  const wire::CdrStruct* schema = wire::FindCdrStruct(type.getName());
  const Status st = wire::CheckCdr(*schema, {payload.data, payload.length});
  if (!st.ok()) Finding(std::string(Svc::kName) + " reply is refused by clients: " + st.ToString());
}

// JSON as himmctl prints it, without the replacement DumpJson does: invalid text throws.
void PrintsAsJson(const nlohmann::json& j, const char* what) {
  try {
    (void)j.dump();
  } catch (const nlohmann::json::exception& e) {
    Finding(std::string(what) + " does not print as JSON: " + e.what());
  }
}

// himmd's core over a store of its own, for the life of the fuzzing process (never freed:
// its threads run until exit).
himm::server::MemoryService& Memory() {
  static himm::server::Core* core = [] {
    char dir[] = "/tmp/himm-fuzz-XXXXXX";
    if (mkdtemp(dir) == nullptr) Finding("no temporary folder");
    static const std::string path = dir;
    std::atexit([] { std::filesystem::remove_all(path); });
    himm::server::ServerConfig config;
    config.store.path = path + "/himm.db";
    config.store.synchronous = "normal";  // no fsync per input; the checks read, not recover
    config.store.reserve_bytes = 0;
    auto started = himm::server::Core::Start(config);
    if (!started.ok()) Finding("the core does not start: " + started.status().ToString());
    return started->release();
  }();
  return core->service();
}

// Everything the memory holds, read back: every episode listed and printed, every rule, and
// the episode the write touched (`episode_id`, when it names one) through every read of one
// episode, its map rendered at the largest scale a client may ask.
void ReadEverythingBack(himm::server::MemoryService& m, const std::string& episode_id) {
  himm::EpisodeFilter filter;
  do {
    const auto page = m.ListEpisodes(filter);
    if (!Readable(page, "list_episodes")) return;
    Sendable<wire::ListEpisodesService>(*page);
    for (const himm::Episode& e : page->episodes) PrintsAsJson(himm::ToJson(e), "an episode");
    filter.page_token = page->next_page_token;
  } while (!filter.page_token.empty());
  if (const auto rules = m.ListRules("", ""); Readable(rules, "list_rules")) {
    for (const himm::Rule& r : *rules) {
      PrintsAsJson({{"key", r.key},
                 {"when", r.when},
                 {"then", r.then},
                 {"question", r.question},
                 {"category", r.category}},
                "a rule");
    }
    Sendable<wire::ListRulesService>(*rules);
  }
  if (episode_id.empty()) return;
  if (const auto got = m.GetEpisode(episode_id); Readable(got, "get_episode")) {
    Sendable<wire::GetEpisodeService>(*got);
  }
  if (const auto obs = m.GetObservation(episode_id, 0, true, true);
      Readable(obs, "get_observation")) {
    PrintsAsJson(nlohmann::json{{"decision_log", obs->observation.decision_log}}, "a step log");
    Sendable<wire::GetObservationService>(*obs);
  }
  himm::MapQuery q;
  q.episode_id = episode_id;
  q.options.include_png = true;
  q.options.pixels_per_cell = himm::kMaxPixelsPerCell;
  if (const auto map = m.GetMap(q); Readable(map, "get_map")) {
    Sendable<wire::GetMapService>(*map);
  }
}

// A request of a writing service, decoded as himmd decodes it: applied, and when accepted,
// everything read back.
template <typename Svc>
void ApplyAndReadBack(const typename Svc::Request& request) {
  auto query = Svc::Decode(request);
  if (!query.ok()) return;
  himm::server::MemoryService& m = Memory();
  Status applied;
  std::string episode_id;
  if constexpr (std::is_same_v<Svc, wire::BeginEpisodeService>) {
    auto begun = m.BeginEpisode(*query);
    applied = begun.status();
    if (begun.ok()) episode_id = begun->episode_id;
  } else if constexpr (std::is_same_v<Svc, wire::EndEpisodeService>) {
    applied = m.EndEpisode(query->episode_id, query->end_ns, query->outcome).status();
    episode_id = query->episode_id;
  } else if constexpr (std::is_same_v<Svc, wire::IngestObservationService>) {
    applied = m.IngestObservation(*query).status();
    episode_id = query->episode_id;
  } else if constexpr (std::is_same_v<Svc, wire::ImportRulesService>) {
    applied = m.ImportRules(*query).status();
  } else {
    return;
  }
  if (applied.ok()) ReadEverythingBack(m, episode_id);
}

template <typename Msg, typename Base>
void Decode(const uint8_t* data, size_t size) {
  static himm::wire::CheckedType<Msg, Base> type(himm::wire::CdrLimits{});
  eprosima::fastrtps::rtps::SerializedPayload_t payload(static_cast<uint32_t>(size));
  if (size > 0) std::memcpy(payload.data, data, size);
  payload.length = static_cast<uint32_t>(size);
  Msg msg;
  (void)type.deserialize(&payload, &msg);
  (void)himm::wire::TakeDecodeError();
}

// As himmd's request readers take a request; the sample when it decoded cleanly.
template <typename Msg, typename Base>
std::optional<Msg> DecodeRequest(const uint8_t* data, size_t size, bool strip) {
  static himm::wire::RequestType<Msg, Base> type(himm::wire::CdrLimits{});
  eprosima::fastrtps::rtps::SerializedPayload_t payload(static_cast<uint32_t>(size));
  if (size > 0) std::memcpy(payload.data, data, size);
  payload.length = static_cast<uint32_t>(size);
  himm::wire::RequestSample<Msg> sample;
  sample.strip = strip;
  const bool decoded = type.deserialize(&payload, &sample);
  if (!himm::wire::TakeDecodeError().ok() || !decoded) return std::nullopt;
  return std::move(sample.msg);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  constexpr size_t kServices = std::tuple_size_v<wire::AllServices>;
  constexpr size_t kActions = std::tuple_size_v<wire::AllActions>;
  constexpr size_t kTypes = 2 * kServices + 5 * kActions + 3;
  const size_t pick = data[0] % kTypes;
  const bool strip = (data[0] / kTypes) % 2 == 1;
  const uint8_t* body = data + 1;
  const size_t n = size - 1;
  size_t i = 0;
  std::apply(
      [&](auto... svc) {
        auto one = [&](auto s) {
          using Svc = decltype(s);
          if (pick == i) {
            auto request =
                DecodeRequest<typename Svc::Request, typename Svc::RequestType>(body, n, strip);
            if (request) ApplyAndReadBack<Svc>(*request);
          }
          if (pick == i + 1) Decode<typename Svc::Response, typename Svc::ResponseType>(body, n);
          i += 2;
        };
        (one(svc), ...);
      },
      wire::AllServices{});
  std::apply(
      [&](auto... act) {
        auto one = [&](auto a) {
          using Act = decltype(a);
          if (pick == i) {
            DecodeRequest<typename Act::SendGoalRequest, typename Act::SendGoalRequestType>(body, n,
                                                                                            strip);
          }
          if (pick == i + 1) {
            Decode<typename Act::SendGoalResponse, typename Act::SendGoalResponseType>(body, n);
          }
          if (pick == i + 2) {
            DecodeRequest<typename Act::GetResultRequest, typename Act::GetResultRequestType>(
                body, n, strip);
          }
          if (pick == i + 3) {
            Decode<typename Act::GetResultResponse, typename Act::GetResultResponseType>(body, n);
          }
          if (pick == i + 4) {
            Decode<typename Act::FeedbackMessage, typename Act::FeedbackMessageType>(body, n);
          }
          i += 5;
        };
        (one(act), ...);
      },
      wire::AllActions{});
  if (pick == i) DecodeRequest<wire::CancelRequest, wire::CancelRequestType>(body, n, strip);
  if (pick == i + 1) Decode<wire::CancelResponse, wire::CancelResponseType>(body, n);
  if (pick == i + 2) Decode<wire::StatusArray, wire::StatusArrayType>(body, n);
  return 0;
}
