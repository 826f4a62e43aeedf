#pragma once

// How himmd's components are doing, as it publishes it on /diagnostics (docs/operations.md,
// "Diagnostics"): a level, a message a person can act on and the figures behind them.

#include <cstdint>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "himm/common/mutex.h"
#include "himm/common/status.h"

namespace himm {

// diagnostic_msgs/DiagnosticStatus's levels.
enum class HealthLevel : uint8_t { kOk = 0, kWarn = 1, kError = 2 };

struct ComponentHealth {
  std::string name{};  // "store", "queues", "mapper", "index", "reasoner", "embedder <space>"
  HealthLevel level = HealthLevel::kOk;
  std::string message = "ok";
  std::vector<std::pair<std::string, std::string>> values{};

  void Add(std::string key, std::string value) {
    values.emplace_back(std::move(key), std::move(value));
  }
  template <typename Number>
  requires std::is_arithmetic_v<Number>
  void Add(std::string key, Number value) {
    values.emplace_back(std::move(key), std::to_string(value));
  }
  // Raises the level to `to` with `why` as the message; a lower or equal level changes nothing,
  // so the first of the worst reasons is the one reported.
  void Raise(HealthLevel to, std::string why);

  bool operator==(const ComponentHealth&) const = default;
};

// The outcomes of a remote backend's calls (an LLM or embeddings endpoint). Thread-safe.
class CallHealth {
 public:
  // Failures in a row from which the backend is reported ERROR; one failure is a WARN.
  static constexpr uint64_t kErrorAfter = 3;

  void Record(const Status& outcome);
  // Adds the counts and the last error to `h` and raises it: WARN while the latest call
  // failed, ERROR once kErrorAfter calls in a row did. A success returns it to OK.
  void Report(ComponentHealth& h) const;

 private:
  mutable Mutex mu_;
  uint64_t calls_ HIMM_GUARDED_BY(mu_) = 0;
  uint64_t failures_ HIMM_GUARDED_BY(mu_) = 0;
  uint64_t in_a_row_ HIMM_GUARDED_BY(mu_) = 0;
  std::string last_error_ HIMM_GUARDED_BY(mu_);
};

}  // namespace himm
