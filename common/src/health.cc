#include "himm/common/health.h"

namespace himm {

void ComponentHealth::Raise(HealthLevel to, std::string why) {
  if (to <= level) return;
  level = to;
  message = std::move(why);
}

void CallHealth::Record(const Status& outcome) {
  MutexLock lock(mu_);
  ++calls_;
  if (outcome.ok()) {
    in_a_row_ = 0;
    return;
  }
  ++failures_;
  ++in_a_row_;
  last_error_ = outcome.ToString();
}

void CallHealth::Report(ComponentHealth& h) const {
  MutexLock lock(mu_);
  h.Add("calls", calls_);
  h.Add("failed calls", failures_);
  h.Add("failed in a row", in_a_row_);
  if (!last_error_.empty()) h.Add("last error", last_error_);
  if (in_a_row_ >= kErrorAfter) {
    h.Raise(HealthLevel::kError,
            "the last " + std::to_string(in_a_row_) + " calls failed: " + last_error_);
  } else if (in_a_row_ > 0) {
    h.Raise(HealthLevel::kWarn, "the last call failed: " + last_error_);
  }
}

}  // namespace himm
