#pragma once

// Conversions between the generated DDS types and the domain model, done at the service
// edge only. FromWire validates enumerations given as strings and fails with
// INVALID_ARGUMENT; range and consistency checks are himm/common/validation.h's job.

#include <optional>
#include <utility>
#include <vector>

#include "himm/common/occupancy_map.h"
#include "himm/common/service_types.h"
#include "himm/common/status.h"
#include "himm/common/types.h"
#include "himm_msgs/msg/Events.h"
#include "himm_msgs/msg/Types.h"

namespace himm::wire {

void ToWire(const Status& in, himm_msgs::msg::ReplyStatus* out);
Status FromWire(const himm_msgs::msg::ReplyStatus& in);

void ToWire(const Eigen::Vector3d& in, himm_msgs::msg::Point* out);
Eigen::Vector3d FromWire(const himm_msgs::msg::Point& in);

void ToWire(const Pose& in, himm_msgs::msg::Pose* out);
Pose FromWire(const himm_msgs::msg::Pose& in);

void ToWire(const Outcome& in, himm_msgs::msg::Outcome* out);
Result<Outcome> FromWire(const himm_msgs::msg::Outcome& in);

void ToWire(const Episode& in, himm_msgs::msg::Episode* out);
Result<Episode> FromWire(const himm_msgs::msg::Episode& in);

void ToWire(const Observation& in, himm_msgs::msg::Observation* out);
Result<Observation> FromWire(const himm_msgs::msg::Observation& in);

void ToWire(const Decomposition& in, himm_msgs::msg::Decomposition* out);
Decomposition FromWire(const himm_msgs::msg::Decomposition& in);

void ToWire(const Evidence& in, himm_msgs::msg::Evidence* out);
Result<Evidence> FromWire(const himm_msgs::msg::Evidence& in);

void ToWire(const Image& in, himm_msgs::msg::Image* out);
Result<Image> FromWire(const himm_msgs::msg::Image& in);
void ToWire(const Embedding& in, himm_msgs::msg::Embedding* out);
Embedding FromWire(const himm_msgs::msg::Embedding& in);

void ToWire(const Frontier& in, himm_msgs::msg::Frontier* out);
Frontier FromWire(const himm_msgs::msg::Frontier& in);
void ToWire(const MapMark& in, himm_msgs::msg::MapMark* out);
MapMark FromWire(const himm_msgs::msg::MapMark& in);

void ToWire(const ObjectReport& in, himm_msgs::msg::ObjectInstance* out);
Result<ObjectReport> FromWire(const himm_msgs::msg::ObjectInstance& in);
void ToWire(const ObjectEvent& in, himm_msgs::msg::ObjectEvent* out);
ObjectEvent FromWire(const himm_msgs::msg::ObjectEvent& in);

void ToWire(const RecallCandidate& in, himm_msgs::msg::RecallCandidate* out);
RecallCandidate FromWire(const himm_msgs::msg::RecallCandidate& in);

void ToWire(const Rule& in, himm_msgs::msg::Rule* out);
Result<Rule> FromWire(const himm_msgs::msg::Rule& in);
void ToWire(const ExtractionRecord& in, himm_msgs::msg::ExtractionRecord* out);
ExtractionRecord FromWire(const himm_msgs::msg::ExtractionRecord& in);

// At most MemoryEvent::kMaxRuleIds rule ids go on the wire; `count` keeps the total.
void ToWire(const MemoryEvent& in, himm_msgs::msg::MemoryEvent* out);
Result<MemoryEvent> FromWire(const himm_msgs::msg::MemoryEvent& in);

// Every element of `in` with its ToWire.
template <typename In, typename Out>
void ToWireAll(const std::vector<In>& in, std::vector<Out>* out) {
  out->resize(in.size());
  for (size_t i = 0; i < in.size(); ++i) ToWire(in[i], &(*out)[i]);
}

// An optional value is a sequence bounded to one element.
template <typename In, typename Out>
void ToWireOptional(const std::optional<In>& in, std::vector<Out>* out) {
  out->clear();
  if (!in) return;
  out->emplace_back();
  ToWire(*in, &out->back());
}

namespace detail {
template <typename T>
struct Unwrap {
  using type = T;
  static constexpr bool kResult = false;
};
template <typename T>
struct Unwrap<Result<T>> {
  using type = T;
  static constexpr bool kResult = true;
};
template <typename In>
using FromWireOf = Unwrap<decltype(FromWire(std::declval<const In&>()))>;
}  // namespace detail

// Every element of `in` with its FromWire; the first failure when one fails.
template <typename In>
Result<std::vector<typename detail::FromWireOf<In>::type>> FromWireAll(const std::vector<In>& in) {
  std::vector<typename detail::FromWireOf<In>::type> out;
  out.reserve(in.size());
  for (const auto& w : in) {
    if constexpr (detail::FromWireOf<In>::kResult) {
      HIMM_ASSIGN_OR_RETURN(auto v, FromWire(w));
      out.push_back(std::move(v));
    } else {
      out.push_back(FromWire(w));
    }
  }
  return out;
}

// The optional value a sequence bounded to one element carries; for conversions that check
// their input, as a Result.
template <typename In>
auto FromWireOptional(const std::vector<In>& in) {
  using T = typename detail::FromWireOf<In>::type;
  if constexpr (detail::FromWireOf<In>::kResult) {
    // A checked conversion: its error, or the value.
    if (in.empty()) return Result<std::optional<T>>(std::optional<T>());
    Result<T> v = FromWire(in.front());
    if (!v.ok()) return Result<std::optional<T>>(v.status());
    return Result<std::optional<T>>(std::optional<T>(std::move(*v)));
  } else {
    return in.empty() ? std::nullopt : std::optional<T>(FromWire(in.front()));
  }
}

}  // namespace himm::wire
