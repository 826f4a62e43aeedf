#pragma once

// One ROS 2 action served by himmd (internal to server/dds; docs/protocol.md, "Actions").
//
// The goal lifecycle is ROS 2's (rcl_action): a goal sent to <name>/_action/send_goal is
// accepted with its time stamp and queued; goals run one at a time in the order accepted, on
// the action's own thread (they are long: they must not hold a request worker), each once
// the feedback writer has matched its client's reader (or after dds.reply_wait_ms); each
// step reports on <name>/_action/feedback; <name>/_action/get_result answers when the goal
// has ended, after its feedback has been acknowledged (for up to a second);
// <name>/_action/cancel_goal cancels one goal, all goals accepted up to a time, or all, with
// CancelGoal's return codes; <name>/_action/status carries every goal's state whenever one
// changes, the last array kept for late readers. An ended goal's result is kept for
// kResultKeepNs (at most kMaxEnded goals), then forgotten: get_result answers UNKNOWN.
//
// What a client cannot learn from send_goal's bare `accepted` it gets from the result: a goal
// that cannot be decoded, is invalid or is not the caller's to run is accepted and ends at
// once ABORTED, with the code and message in its result's status. Only a goal himmd cannot
// take at all is rejected: when it is shutting down, or kMaxQueued goals wait already. A
// goal sent again with the same id (a client's retry) gets the first answer again.

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "edge.h"
#include "himm/common/mutex.h"
#include "himm/wire/actions.h"
#include "himm/wire/convert.h"

namespace himm::server::edge {

template <typename Act>
class ActionEndpoint final : public Endpoint {
 public:
  using Goal = typename Act::Goal;
  using Progress = typename Act::Progress;
  using Final = typename Act::Final;
  using OnProgress = std::function<void(const Progress&)>;
  using Canceled = std::function<bool()>;
  // Runs one goal for `caller`: reports each step, stops early once `canceled()`.
  using Handler =
      std::function<Result<Final>(const Goal&, const Caller&, const OnProgress&, const Canceled&)>;

  static constexpr int64_t kResultKeepNs = int64_t{600} * 1'000'000'000;  // 10 minutes
  static constexpr size_t kMaxEnded = 64;
  static constexpr size_t kMaxQueued = 16;
  static constexpr size_t kMaxWaiting = 64;  // get_result requests held per goal
  static constexpr int kFeedbackAckWaitMs = 1000;

  // `goal_limits`: of send_goal requests; the other services' requests are small.
  // `feedback_qos` and `status_qos`: ROS 2's defaults for those topics (see DdsServer).
  ActionEndpoint(const Edge& edge, const wire::CdrLimits& goal_limits,
                 const wire::CdrLimits& small_limits, dds::DataWriterQos feedback_qos,
                 dds::DataWriterQos status_qos, Handler handler)
      : edge_(edge),
        feedback_qos_(std::move(feedback_qos)),
        status_qos_(std::move(status_qos)),
        handler_(std::move(handler)),
        send_goal_(wire::ActionService(Act::kName, "send_goal"), edge, goal_limits,
                   [this](auto sample, const Status& decoded, Requester from) {
                     OnSendGoal(sample->msg, decoded, from);
                   }),
        get_result_(
            wire::ActionService(Act::kName, "get_result"), edge, small_limits,
            [this](auto sample, const Status&, Requester from) { OnGetResult(sample->msg, from); }),
        cancel_goal_(wire::ActionService(Act::kName, "cancel_goal"), edge, small_limits,
                     [this](auto sample, const Status& decoded, Requester from) {
                       OnCancelGoal(sample->msg, decoded, from);
                     }) {}

  ~ActionEndpoint() override { Close(); }

  Status Create() {
    HIMM_RETURN_IF_ERROR(send_goal_.Create());
    HIMM_RETURN_IF_ERROR(get_result_.Create());
    HIMM_RETURN_IF_ERROR(cancel_goal_.Create());
    HIMM_RETURN_IF_ERROR(feedback_.Create(edge_.participant, edge_.publisher,
                                          dds::TypeSupport(new typename Act::FeedbackMessageType()),
                                          wire::ActionTopic(Act::kName, "feedback"), feedback_qos_,
                                          std::string(Act::kName) + " feedback",
                                          &feedback_readers_));
    {
      MutexLock lock(mu_);
      HIMM_RETURN_IF_ERROR(status_.Create(edge_.participant, edge_.publisher,
                                          dds::TypeSupport(new wire::StatusArrayType()),
                                          wire::ActionTopic(Act::kName, "status"), status_qos_,
                                          std::string(Act::kName) + " status"));
    }
    runner_ = std::thread([this] { RunGoals(); });
    return Status::Ok();
  }

  // Cancels every goal (the running one stops after its current step), waits for the
  // runner and deletes the endpoints. Idempotent.
  void Close() override {
    {
      MutexLock lock(mu_);
      if (closed_) return;
      closed_ = true;
      for (auto& [id, g] : goals_) {
        if (!wire::IsTerminal(g->state)) g->cancel = true;
      }
      while (!queue_.empty()) {
        End(*queue_.front(), wire::GoalState::kCanceled, Status::Ok(), Final());
        queue_.pop_front();
      }
    }
    cv_.NotifyAll();
    if (runner_.joinable()) runner_.join();
    send_goal_.Close();
    get_result_.Close();
    cancel_goal_.Close();
    feedback_.Close();
    MutexLock lock(mu_);
    status_.Close();
  }

 private:
  using SendGoalChannel =
      ServiceChannel<typename Act::SendGoalRequest, typename Act::SendGoalRequestType,
                     typename Act::SendGoalResponse, typename Act::SendGoalResponseType>;
  using GetResultChannel =
      ServiceChannel<typename Act::GetResultRequest, typename Act::GetResultRequestType,
                     typename Act::GetResultResponse, typename Act::GetResultResponseType>;
  using CancelChannel = ServiceChannel<wire::CancelRequest, wire::CancelRequestType,
                                       wire::CancelResponse, wire::CancelResponseType>;

  struct GoalRecord {
    wire::GoalId id{};
    builtin_interfaces::msg::Time stamp;  // when accepted
    wire::GoalState state = wire::GoalState::kAccepted;
    Goal goal;
    Caller caller;
    rtps::GuidPrefix_t requester;  // the participant that sent it, to hear its feedback
    bool cancel = false;
    int64_t ended_ns = 0;
    std::shared_ptr<typename Act::GetResultResponse> result;  // once ended
    std::vector<Requester> waiting;  // get_result requests held until it ends
  };
  using GoalPtr = std::shared_ptr<GoalRecord>;

  static int64_t StampNs(const builtin_interfaces::msg::Time& t) {
    return int64_t{t.sec()} * 1'000'000'000 + t.nanosec();
  }

  void OnSendGoal(const typename Act::SendGoalRequest& request, const Status& decoded,
                  const Requester& from) {
    const wire::GoalId& id = request.goal_id().uuid();
    auto reply = std::make_shared<typename Act::SendGoalResponse>();
    {
      MutexLock lock(mu_);
      Expire();
      if (auto it = goals_.find(id); it != goals_.end()) {  // a retry: the same answer
        reply->accepted(true);
        reply->stamp(it->second->stamp);
      } else if (closed_ || !edge_.accepting->load() || queue_.size() >= kMaxQueued) {
        spdlog::warn("event=goal_rejected action={} goal={} message=\"{}\"", Act::kName,
                     wire::ToHex(id),
                     queue_.size() >= kMaxQueued
                         ? std::to_string(kMaxQueued) + " goals wait already; send it later"
                         : std::string("himmd is shutting down; send it on restart"));
        reply->accepted(false);
      } else {
        auto g = std::make_shared<GoalRecord>();
        g->id = id;
        const int64_t now = edge_.clock->NowNs();
        g->stamp.sec(static_cast<int32_t>(now / 1'000'000'000));
        g->stamp.nanosec(static_cast<uint32_t>(now % 1'000'000'000));
        g->caller = from.caller;
        g->requester = from.request_writer.guidPrefix;
        goals_[id] = g;
        reply->accepted(true);
        reply->stamp(g->stamp);
        Result<Goal> goal = decoded.ok()
                                ? Act::Decode(request.goal())
                                : Result<Goal>(decoded.WithContext("goal could not be decoded"));
        if (!goal.ok()) {
          spdlog::info("event=goal_aborted action={} goal={} code={} message=\"{}\"", Act::kName,
                       wire::ToHex(id), CodeName(goal.status().code()), goal.status().message());
          End(*g, wire::GoalState::kAborted, goal.status(), Final());
        } else {
          g->goal = std::move(goal).value();
          queue_.push_back(g);
          spdlog::info("event=goal_accepted action={} goal={} identity=\"{}\" queued={}",
                       Act::kName, wire::ToHex(id), from.caller.ToString(), queue_.size());
          PublishStatus();
        }
      }
    }
    cv_.NotifyAll();
    send_goal_.Reply(from, std::move(reply));
  }

  void OnGetResult(const typename Act::GetResultRequest& request, const Requester& from) {
    const wire::GoalId& id = request.goal_id().uuid();
    std::shared_ptr<const typename Act::GetResultResponse> reply;
    {
      MutexLock lock(mu_);
      Expire();
      auto it = goals_.find(id);
      if (it == goals_.end()) {
        auto unknown = std::make_shared<typename Act::GetResultResponse>();
        unknown->status(static_cast<int8_t>(wire::GoalState::kUnknown));
        wire::ToWire(Status::NotFound("no goal " + wire::ToHex(id) +
                                      " (never sent, or ended longer ago than results are kept)"),
                     &unknown->result().status());
        reply = std::move(unknown);
      } else if (it->second->result != nullptr) {
        reply = it->second->result;
      } else if (it->second->waiting.size() >= kMaxWaiting) {  // a flood: answered "not yet"
        auto busy = std::make_shared<typename Act::GetResultResponse>();
        busy->status(static_cast<int8_t>(it->second->state));
        wire::ToWire(Status::Unavailable(std::to_string(kMaxWaiting) +
                                         " get_result requests wait for this goal already; "
                                         "ask again later"),
                     &busy->result().status());
        reply = std::move(busy);
      } else {
        it->second->waiting.push_back(from);  // answered when it ends
        return;
      }
    }
    get_result_.Reply(from, std::move(reply));
  }

  // rcl_action's rules: a zero id and zero stamp cancel every goal; a zero id and a stamp,
  // the goals accepted at or before it; an id and a zero stamp, that goal; both, that goal
  // and those up to the stamp.
  void OnCancelGoal(const wire::CancelRequest& request, const Status& decoded,
                    const Requester& from) {
    auto reply = std::make_shared<wire::CancelResponse>();
    const wire::GoalId& id = request.goal_info().goal_id().uuid();
    {
      MutexLock lock(mu_);
      if (!decoded.ok()) {
        reply->return_code(static_cast<int8_t>(wire::CancelCode::kRejected));
      } else {
        const bool zero_id = std::all_of(id.begin(), id.end(), [](uint8_t b) { return b == 0; });
        int64_t up_to = StampNs(request.goal_info().stamp());
        auto code = wire::CancelCode::kNone;
        std::vector<GoalPtr> chosen;
        if (!zero_id && up_to == 0) {
          auto it = goals_.find(id);
          if (it == goals_.end()) {
            code = wire::CancelCode::kUnknownGoal;
          } else if (wire::IsTerminal(it->second->state)) {
            code = wire::CancelCode::kTerminated;
          } else {
            chosen.push_back(it->second);
          }
        } else {
          if (zero_id && up_to == 0) up_to = INT64_MAX;
          for (auto& [gid, g] : goals_) {
            if (!wire::IsTerminal(g->state) && (StampNs(g->stamp) <= up_to || gid == id)) {
              chosen.push_back(g);
            }
          }
          if (chosen.empty()) code = wire::CancelCode::kRejected;  // as rclcpp answers
        }
        for (const GoalPtr& g : chosen) {
          action_msgs::msg::GoalInfo& info = reply->goals_canceling().emplace_back();
          info.goal_id().uuid(g->id);
          info.stamp(g->stamp);
          Cancel(g);
        }
        reply->return_code(static_cast<int8_t>(code));
        spdlog::info("event=goal_cancel action={} goal={} canceling={} return_code={}", Act::kName,
                     wire::ToHex(id), chosen.size(), static_cast<int>(code));
        if (!chosen.empty()) PublishStatus();
      }
    }
    cancel_goal_.Reply(from, std::move(reply));
  }

  // A queued goal ends CANCELED at once; a running one is told to stop.
  void Cancel(const GoalPtr& g) HIMM_REQUIRES(mu_) {
    g->cancel = true;
    if (g->state == wire::GoalState::kExecuting) {
      g->state = wire::GoalState::kCanceling;
    } else if (g->state == wire::GoalState::kAccepted) {
      queue_.erase(std::remove(queue_.begin(), queue_.end(), g), queue_.end());
      End(*g, wire::GoalState::kCanceled, Status::Ok(), Final());
    }
  }

  // The runner: one goal at a time, in the order accepted.
  void RunGoals() {
    MutexLock lock(mu_);
    while (true) {
      cv_.Wait(lock, [&]() HIMM_REQUIRES(mu_) { return closed_ || !queue_.empty(); });
      if (queue_.empty()) return;  // closed
      GoalPtr g = queue_.front();
      queue_.pop_front();
      g->state = wire::GoalState::kExecuting;
      PublishStatus();
      lock.Unlock();
      // A client makes its feedback reader with the goal, so the feedback writer may not have
      // matched it yet: the first steps' feedback would reach no one. Wait for it a while.
      if (!feedback_readers_.WaitFor(g->requester, edge_.reply_wait_ms)) {
        spdlog::info(
            "event=feedback_unmatched action={} goal={} message=\"the requester's "
            "feedback reader did not match within dds.reply_wait_ms; running anyway\"",
            Act::kName, wire::ToHex(g->id));
      }
      Result<Final> final = Run(*g);
      // The goal's feedback reaches its readers before its result does: a client then has
      // every step's feedback in hand when the result comes (the wait is bounded: a reader
      // that stopped acknowledging holds no one up for long).
      if (!feedback_.WaitForAcknowledgments(kFeedbackAckWaitMs)) {
        spdlog::debug("event=feedback_unacknowledged action={} goal={}", Act::kName,
                      wire::ToHex(g->id));
      }
      lock.Lock();
      if (!final.ok()) {
        End(*g, wire::GoalState::kAborted, final.status(), Final());
      } else {
        End(*g, final->canceled ? wire::GoalState::kCanceled : wire::GoalState::kSucceeded,
            Status::Ok(), *final);
      }
    }
  }

  Result<Final> Run(GoalRecord& g) {
    spdlog::info("event=goal_executing action={} goal={}", Act::kName, wire::ToHex(g.id));
    auto on_progress = [this, &g](const Progress& p) {
      typename Act::FeedbackMessage msg;
      msg.goal_id().uuid(g.id);
      Act::Encode(p, &msg.feedback());
      if (!feedback_.Write(&msg)) {
        spdlog::warn("event=feedback_failed action={} goal={}", Act::kName, wire::ToHex(g.id));
      }
    };
    auto canceled = [this, &g] {
      MutexLock lock(mu_);
      return g.cancel;
    };
    try {
      return handler_(g.goal, g.caller, on_progress, canceled);
    } catch (const std::exception& e) {
      return Status::Internal(std::string("unexpected error: ") + e.what());
    }
  }

  // Records the goal's end, answers the get_result requests that waited for it and
  // publishes the new state.
  void End(GoalRecord& g, wire::GoalState state, const Status& status, const Final& final)
      HIMM_REQUIRES(mu_) {
    g.state = state;
    g.ended_ns = edge_.clock->MonotonicNs();
    auto result = std::make_shared<typename Act::GetResultResponse>();
    result->status(static_cast<int8_t>(state));
    Act::Encode(final, &result->result());
    wire::ToWire(status, &result->result().status());
    g.result = result;
    spdlog::info("event=goal_ended action={} goal={} state={} code={} message=\"{}\"", Act::kName,
                 wire::ToHex(g.id), wire::ToString(state), CodeName(status.code()),
                 status.message());
    for (const Requester& r : std::exchange(g.waiting, {})) {
      get_result_.Reply(r, result);
    }
    PublishStatus();
  }

  // Forgets the goals ended longer than kResultKeepNs ago, and the oldest beyond kMaxEnded.
  void Expire() HIMM_REQUIRES(mu_) {
    const int64_t now = edge_.clock->MonotonicNs();
    std::vector<std::pair<int64_t, wire::GoalId>> ended;
    for (const auto& [id, g] : goals_) {
      if (g->result != nullptr && g->waiting.empty()) ended.emplace_back(g->ended_ns, id);
    }
    std::sort(ended.begin(), ended.end());
    size_t left = ended.size();
    bool changed = false;
    for (const auto& [ended_ns, id] : ended) {
      if (now - ended_ns < kResultKeepNs && left <= kMaxEnded) break;
      goals_.erase(id);
      --left;
      changed = true;
    }
    if (changed) PublishStatus();
  }

  // Every goal himmd knows and its state.
  void PublishStatus() HIMM_REQUIRES(mu_) {
    wire::StatusArray array;
    for (const auto& [id, g] : goals_) {
      action_msgs::msg::GoalStatus& s = array.status_list().emplace_back();
      s.goal_info().goal_id().uuid(id);
      s.goal_info().stamp(g->stamp);
      s.status(static_cast<int8_t>(g->state));
    }
    if (!status_.Write(&array)) spdlog::warn("event=goal_status_failed action={}", Act::kName);
  }

  const Edge& edge_;
  const dds::DataWriterQos feedback_qos_;
  const dds::DataWriterQos status_qos_;
  Handler handler_;
  Mutex mu_;
  CondVar cv_;
  std::map<wire::GoalId, GoalPtr> goals_ HIMM_GUARDED_BY(mu_);
  std::deque<GoalPtr> queue_ HIMM_GUARDED_BY(mu_);  // accepted, not yet running
  bool closed_ HIMM_GUARDED_BY(mu_) = false;
  // The feedback writer's matched readers, by participant.
  class MatchedReaders final : public dds::DataWriterListener {
   public:
    void on_publication_matched(dds::DataWriter* /*writer*/,
                                const dds::PublicationMatchedStatus& status) override {
      const rtps::GUID_t guid = rtps::iHandle2GUID(status.last_subscription_handle);
      {
        MutexLock lock(mu_);
        if (status.current_count_change > 0) {
          prefixes_.insert(guid.guidPrefix);
        } else if (status.current_count_change < 0) {
          if (auto it = prefixes_.find(guid.guidPrefix); it != prefixes_.end()) prefixes_.erase(it);
        }
      }
      cv_.NotifyAll();
    }
    // Whether a reader of participant `prefix` is matched, waiting up to `ms` for one.
    bool WaitFor(const rtps::GuidPrefix_t& prefix, uint32_t ms) {
      MutexLock lock(mu_);
      return cv_.WaitFor(lock, std::chrono::milliseconds(ms),
                         [&]() HIMM_REQUIRES(mu_) { return prefixes_.contains(prefix); });
    }

   private:
    Mutex mu_;
    CondVar cv_;
    std::multiset<rtps::GuidPrefix_t> prefixes_ HIMM_GUARDED_BY(mu_);
  };

  MatchedReaders feedback_readers_;  // before the writer it listens to
  PublishedTopic feedback_;          // written by the runner
  PublishedTopic status_ HIMM_GUARDED_BY(mu_);
  SendGoalChannel send_goal_;  // the channels last: their listeners call into the above
  GetResultChannel get_result_;
  CancelChannel cancel_goal_;
  std::thread runner_;
};

}  // namespace himm::server::edge
