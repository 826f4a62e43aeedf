#pragma once

// The himm actions: ROS 2 actions for the long operations, each declared once like the
// services (himm/wire/services.h): its ROS 2 action name, its generated types, whether its
// goals carry bulk data, the domain types of its goal, feedback and result and their codec
// (src/action_codecs.cc).
//
// An action is served over ROS 2's action topics (docs/protocol.md, "Actions"): the services
// <name>/_action/send_goal, get_result and cancel_goal and the topics <name>/_action/feedback
// and status, with the action_msgs types every ROS 2 action client speaks.

#include <array>
#include <cstdint>
#include <string>
#include <string_view>
#include <tuple>

#include "himm/common/service_types.h"
#include "himm/common/status.h"
#include "himm/wire/services.h"
#include "himm_msgs/action/RuleActionsPubSubTypes.h"
#include "ros2/action_msgsPubSubTypes.h"

namespace himm::wire {

// action_msgs/GoalStatus's status.
enum class GoalState : int8_t {
  kUnknown = 0,
  kAccepted = 1,
  kExecuting = 2,
  kCanceling = 3,
  kSucceeded = 4,
  kCanceled = 5,
  kAborted = 6,
};
// "accepted", "executing", ...; "unknown" for any other value.
std::string_view ToString(GoalState s);
inline bool IsTerminal(GoalState s) {
  return s == GoalState::kSucceeded || s == GoalState::kCanceled || s == GoalState::kAborted;
}

// action_msgs/CancelGoal_Response's return_code.
enum class CancelCode : int8_t {
  kNone = 0,         // the goals listed are canceling
  kRejected = 1,     // none could be
  kUnknownGoal = 2,  // no goal has the id
  kTerminated = 3,   // the goal has ended already
};

// unique_identifier_msgs/UUID: a goal's id, chosen at random by its client.
using GoalId = std::array<uint8_t, 16>;
// 32 lowercase hex digits, for logs and messages.
std::string ToHex(const GoalId& id);

// ROS 2 names of an action's parts: ActionService("distill_rules", "send_goal") is the
// service "distill_rules/_action/send_goal" (topics rq/himm/...Request and rr/himm/...Reply),
// ActionTopic("distill_rules", "status") the topic "rt/himm/distill_rules/_action/status".
std::string ActionService(std::string_view action, std::string_view part);
std::string ActionTopic(std::string_view action, std::string_view part);

// The cancel service's types, the same for every action.
using CancelRequest = action_msgs::srv::CancelGoal_Request;
using CancelRequestType = action_msgs::srv::CancelGoal_RequestPubSubType;
using CancelResponse = action_msgs::srv::CancelGoal_Response;
using CancelResponseType = action_msgs::srv::CancelGoal_ResponsePubSubType;
using StatusArray = action_msgs::msg::GoalStatusArray;
using StatusArrayType = action_msgs::msg::GoalStatusArrayPubSubType;

#define HIMM_WIRE_ACTION(Name, ros_name, bulk, role, GoalT, ProgressT, FinalT)            \
  struct Name##Action {                                                                   \
    using SendGoalRequest = himm_msgs::action::Name##_SendGoal_Request;                   \
    using SendGoalRequestType = himm_msgs::action::Name##_SendGoal_RequestPubSubType;     \
    using SendGoalResponse = himm_msgs::action::Name##_SendGoal_Response;                 \
    using SendGoalResponseType = himm_msgs::action::Name##_SendGoal_ResponsePubSubType;   \
    using GetResultRequest = himm_msgs::action::Name##_GetResult_Request;                 \
    using GetResultRequestType = himm_msgs::action::Name##_GetResult_RequestPubSubType;   \
    using GetResultResponse = himm_msgs::action::Name##_GetResult_Response;               \
    using GetResultResponseType = himm_msgs::action::Name##_GetResult_ResponsePubSubType; \
    using FeedbackMessage = himm_msgs::action::Name##_FeedbackMessage;                    \
    using FeedbackMessageType = himm_msgs::action::Name##_FeedbackMessagePubSubType;      \
    using WireGoal = himm_msgs::action::Name##_Goal;                                      \
    using WireFeedback = himm_msgs::action::Name##_Feedback;                              \
    using WireResult = himm_msgs::action::Name##_Result;                                  \
    using Goal = GoalT;                                                                   \
    using Progress = ProgressT;                                                           \
    using Final = FinalT;                                                                 \
    static constexpr std::string_view kName = ros_name;                                   \
    static constexpr bool kBulkGoal = bulk;                                               \
    static constexpr Role kRole = Role::role;                                             \
    /* The result's status is the edge's; these fill and read the rest. */                \
    static void Encode(const Goal& in, WireGoal* out);                                    \
    static Result<Goal> Decode(const WireGoal& in);                                       \
    static void Encode(const Progress& in, WireFeedback* out);                            \
    static Result<Progress> Decode(const WireFeedback& in);                               \
    static void Encode(const Final& in, WireResult* out);                                 \
    static Result<Final> Decode(const WireResult& in);                                    \
  }

// Name, ROS 2 name, bulk goal, role (services.h), Goal, Progress (feedback), Final (result).
HIMM_WIRE_ACTION(DistillRules, "distill_rules", false, kAdmin, DistillGoal, DistillProgress,
                 DistillResult);
HIMM_WIRE_ACTION(ImportRuleSet, "import_rule_set", true, kAdmin, Rules, ImportProgress,
                 ImportProgress);

#undef HIMM_WIRE_ACTION

using AllActions = std::tuple<DistillRulesAction, ImportRuleSetAction>;

}  // namespace himm::wire
