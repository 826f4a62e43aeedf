#pragma once

// One goal of a himm action, from sending it to its result, as a ROS 2 action client does it
// (internal to the client; docs/protocol.md, "Actions"). Each call makes its own endpoints
// of the action's services and feedback topic, waits until they match himmd's, then:
//   - sends the goal with a fresh random id, re-sending the same id as the first-call policy
//     says until himmd answers (a retry gets the first answer again);
//   - asks for the result and hears the goal's feedback meanwhile;
//   - when the caller's `cancel` turns true, sends cancel_goal for the goal once;
//   - returns the result: SUCCEEDED as is, CANCELED with `canceled` set, ABORTED as the
//     error its result carries.
// Replies are told apart by the request's sample identity (himmd names this call's reader in
// the reply's related identity); feedback by the goal id.

#include <fastdds/rtps/common/WriteParams.h>

#include <atomic>
#include <chrono>
#include <fastdds/dds/core/status/PublicationMatchedStatus.hpp>
#include <fastdds/dds/core/status/SubscriptionMatchedStatus.hpp>
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/DataWriterListener.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <functional>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "himm/client/client.h"
#include "himm/common/mutex.h"
#include "himm/wire/actions.h"
#include "himm/wire/checked_type.h"
#include "himm/wire/convert.h"
#include "himm/wire/dds.h"

namespace himm::client::internal {

namespace dds = eprosima::fastdds::dds;
namespace rtps = eprosima::fastrtps::rtps;

// Where an action call runs: the client's participant and its publisher and subscriber.
struct ActionSite {
  dds::DomainParticipant* participant = nullptr;
  dds::Publisher* publisher = nullptr;
  dds::Subscriber* subscriber = nullptr;
  const ClientOptions* options = nullptr;
};

// The first-call policy of docs/protocol.md: re-send after 250 ms, doubling.
inline constexpr int kFirstResendMs = 250;
// How often the caller's cancel is looked at.
inline constexpr int kCancelPollMs = 50;

// One service of an action, for one call: a request writer and a reply reader, and the
// replies to this call's requests as they come.
template <typename Request, typename RequestType, typename Response, typename ResponseType>
class ActionService final : public dds::DataReaderListener, public dds::DataWriterListener {
 public:
  ActionService(const ActionSite& site, std::string name) : site_(site), name_(std::move(name)) {}

  ~ActionService() override {
    if (reader_ != nullptr) {
      reader_->set_listener(nullptr);
      site_.subscriber->delete_datareader(reader_);
    }
    if (writer_ != nullptr) {
      writer_->set_listener(nullptr);
      site_.publisher->delete_datawriter(writer_);
    }
  }

  Status Create() {
    dds::TypeSupport req_type(new RequestType());
    wire::CdrLimits limits;
    limits.max_bytes = site_.options->max_reply_bytes;
    dds::TypeSupport rep_type(new wire::CheckedType<Response, ResponseType>(limits));
    req_type.register_type(site_.participant);
    rep_type.register_type(site_.participant);
    dds::Topic* req = Topic(wire::RequestTopic(name_), req_type.get_type_name());
    dds::Topic* rep = Topic(wire::ReplyTopic(name_), rep_type.get_type_name());
    if (req == nullptr || rep == nullptr) {
      return Status::Internal("cannot create the topics of " + name_);
    }
    reader_ = site_.subscriber->create_datareader(rep, wire::ServiceReaderQos(), this);
    writer_ =
        site_.publisher->create_datawriter(req, wire::ServiceWriterQos(site_.options->dds), this);
    if (reader_ == nullptr || writer_ == nullptr) {
      return Status::PermissionDenied(
          "cannot create the endpoints of " + name_ +
          " (under DDS Security the identity's permissions must grant " +
          wire::RequestTopic(name_) + ": admins may)");
    }
    return Status::Ok();
  }

  bool matched() const { return pub_matched_ > 0 && sub_matched_ > 0; }
  bool server_gone() const { return was_matched_ && pub_matched_ == 0; }

  // Sends `request` (again, on a re-send); the reply to any send answers it.
  void Send(const Request& request) {
    rtps::WriteParams params;
    params.related_sample_identity().writer_guid(reader_->guid());
    MutexLock lock(mu_);
    if (writer_->write(const_cast<Request*>(&request), params)) {
      sent_.push_back(params.sample_identity().sequence_number());
    }
  }

  // The reply, once one came.
  std::optional<Response> TakeReply() {
    MutexLock lock(mu_);
    return std::exchange(reply_, std::nullopt);
  }

  void on_data_available(dds::DataReader* reader) override {
    Response response;
    dds::SampleInfo info;
    while (reader->take_next_sample(&response, &info) ==
           eprosima::fastrtps::types::ReturnCode_t::RETCODE_OK) {
      if (!info.valid_data || !wire::TakeDecodeError().ok()) continue;
      if (info.related_sample_identity.writer_guid() != reader_->guid()) continue;  // another's
      bool ours = false;
      {
        MutexLock lock(mu_);
        for (const auto& sn : sent_)
          ours = ours || sn == info.related_sample_identity.sequence_number();
        if (ours && !reply_) reply_ = std::move(response);
      }
      if (ours) Notify();
    }
  }

  void on_publication_matched(dds::DataWriter*, const dds::PublicationMatchedStatus& s) override {
    pub_matched_ = s.current_count;
    if (s.current_count > 0) was_matched_ = true;
    Notify();
  }
  void on_subscription_matched(dds::DataReader*, const dds::SubscriptionMatchedStatus& s) override {
    sub_matched_ = s.current_count;
    Notify();
  }

  // Wakes the call's waiting thread.
  std::function<void()> notify;

 private:
  dds::Topic* Topic(const std::string& name, const std::string& type) {
    // Another call of this client may have made it already.
    if (auto* d = site_.participant->lookup_topicdescription(name)) {
      return dynamic_cast<dds::Topic*>(d);
    }
    return site_.participant->create_topic(name, type, dds::TOPIC_QOS_DEFAULT);
  }
  void Notify() {
    if (notify) notify();
  }

  const ActionSite& site_;
  const std::string name_;
  dds::DataReader* reader_ = nullptr;
  dds::DataWriter* writer_ = nullptr;
  std::atomic<int> pub_matched_{0};
  std::atomic<int> sub_matched_{0};
  std::atomic<bool> was_matched_{false};
  Mutex mu_;
  std::vector<rtps::SequenceNumber_t> sent_ HIMM_GUARDED_BY(mu_);
  std::optional<Response> reply_ HIMM_GUARDED_BY(mu_);
};

template <typename Act>
class ActionCall final : public dds::DataReaderListener {
 public:
  using Goal = typename Act::Goal;
  using Progress = typename Act::Progress;
  using Final = typename Act::Final;

  ActionCall(const ActionSite& site, const ActionControl<Progress>& control)
      : site_(site),
        control_(control),
        send_goal_(site, wire::ActionService(Act::kName, "send_goal")),
        get_result_(site, wire::ActionService(Act::kName, "get_result")),
        cancel_goal_(site, wire::ActionService(Act::kName, "cancel_goal")) {
    std::random_device rd;
    for (auto& b : id_) b = static_cast<uint8_t>(rd());
    auto wake = [this] {
      { MutexLock lock(mu_); }
      cv_.NotifyAll();
    };
    send_goal_.notify = wake;
    get_result_.notify = wake;
    cancel_goal_.notify = wake;
  }

  ~ActionCall() override {
    if (feedback_ != nullptr) {
      feedback_->set_listener(nullptr);
      site_.subscriber->delete_datareader(feedback_);
    }
  }

  // `timeout_ms`: for finding himmd and for each of its answers to a request; the goal
  // itself may run as long as it takes.
  Result<Final> Run(const Goal& goal, int timeout_ms) {
    HIMM_RETURN_IF_ERROR(send_goal_.Create());
    HIMM_RETURN_IF_ERROR(get_result_.Create());
    HIMM_RETURN_IF_ERROR(cancel_goal_.Create());
    HIMM_RETURN_IF_ERROR(CreateFeedbackReader());
    const auto until = Clock::now() + std::chrono::milliseconds(timeout_ms);
    if (!WaitUntil(until, [&] {
          return send_goal_.matched() && get_result_.matched() && cancel_goal_.matched() &&
                 feedback_matched_ > 0;
        })) {
      return Status::Unavailable("no himmd serves the action /himm/" + std::string(Act::kName) +
                                 " on DDS domain " + std::to_string(site_.options->dds.domain) +
                                 " (waited " + std::to_string(timeout_ms) +
                                 " ms); is the server running?");
    }
    typename Act::SendGoalRequest send;
    send.goal_id().uuid(id_);
    Act::Encode(goal, &send.goal());
    HIMM_ASSIGN_OR_RETURN(typename Act::SendGoalResponse accepted,
                          Exchange(send_goal_, send, timeout_ms, "send_goal"));
    if (!accepted.accepted()) {
      return Status::Unavailable("himmd rejected the goal of /himm/" + std::string(Act::kName) +
                                 ": it is shutting down or has too many goals waiting; retry "
                                 "later");
    }
    typename Act::GetResultRequest ask;
    ask.goal_id().uuid(id_);
    get_result_.Send(ask);
    bool cancel_sent = false;
    while (true) {
      std::optional<typename Act::GetResultResponse> result;
      {
        MutexLock lock(mu_);
        cv_.WaitFor(lock, std::chrono::milliseconds(kCancelPollMs));
      }
      if ((result = get_result_.TakeReply())) {
        TakeFeedback(feedback_);
        return Finish(*result);
      }
      if (get_result_.server_gone()) {
        return Status::Unavailable("himmd went away while running goal " + wire::ToHex(id_) +
                                   " of /himm/" + std::string(Act::kName));
      }
      if (!cancel_sent && control_.cancel && control_.cancel()) {
        wire::CancelRequest cancel;
        cancel.goal_info().goal_id().uuid(id_);
        cancel_goal_.Send(cancel);
        cancel_sent = true;
      }
    }
  }

  void on_data_available(dds::DataReader* reader) override { TakeFeedback(reader); }
  void on_subscription_matched(dds::DataReader*, const dds::SubscriptionMatchedStatus& s) override {
    {
      MutexLock lock(mu_);
      feedback_matched_ = s.current_count;
    }
    cv_.NotifyAll();
  }

 private:
  using Clock = std::chrono::steady_clock;

  // Takes the goal's feedback samples and reports them, in order: from the listener and, once
  // the result is in, from the calling thread for what is still unread (himmd sends the
  // result after its feedback is acknowledged, so by then every step is in the reader).
  void TakeFeedback(dds::DataReader* reader) {
    MutexLock lock(feedback_mu_);
    typename Act::FeedbackMessage msg;
    dds::SampleInfo info;
    while (reader->take_next_sample(&msg, &info) ==
           eprosima::fastrtps::types::ReturnCode_t::RETCODE_OK) {
      if (!info.valid_data || !wire::TakeDecodeError().ok()) continue;
      if (msg.goal_id().uuid() != id_) continue;  // another goal's
      auto p = Act::Decode(msg.feedback());
      if (p.ok() && control_.on_progress) control_.on_progress(*p);
    }
  }

  Status CreateFeedbackReader() {
    dds::TypeSupport type(
        new wire::CheckedType<typename Act::FeedbackMessage, typename Act::FeedbackMessageType>(
            {}));
    type.register_type(site_.participant);
    const std::string name = wire::ActionTopic(Act::kName, "feedback");
    dds::Topic* topic = nullptr;
    if (auto* d = site_.participant->lookup_topicdescription(name)) {
      topic = dynamic_cast<dds::Topic*>(d);
    } else {
      topic = site_.participant->create_topic(name, type.get_type_name(), dds::TOPIC_QOS_DEFAULT);
    }
    if (topic != nullptr) {
      feedback_ = site_.subscriber->create_datareader(topic, wire::ServiceReaderQos(10), this);
    }
    if (feedback_ == nullptr) {
      return Status::PermissionDenied("cannot subscribe to " + name);
    }
    return Status::Ok();
  }

  template <typename Pred>
  bool WaitUntil(Clock::time_point until, Pred ready) {
    MutexLock lock(mu_);
    return cv_.WaitUntil(lock, until, ready);
  }

  // Sends `request` and waits for its reply, re-sending after 250 ms, doubling.
  template <typename Service, typename Request>
  auto Exchange(Service& service, const Request& request, int timeout_ms, const char* what)
      -> Result<typename decltype(service.TakeReply())::value_type> {
    const auto until = Clock::now() + std::chrono::milliseconds(timeout_ms);
    int pause_ms = kFirstResendMs;
    while (true) {
      service.Send(request);
      const auto next = std::min(until, Clock::now() + std::chrono::milliseconds(pause_ms));
      std::optional<typename decltype(service.TakeReply())::value_type> reply;
      WaitUntil(next, [&] { return (reply = service.TakeReply()).has_value(); });
      if (reply) return *reply;
      if (Clock::now() >= until) {
        return Status::DeadlineExceeded("no answer from himmd to " + std::string(what) +
                                        " of /himm/" + std::string(Act::kName) + " within " +
                                        std::to_string(timeout_ms) + " ms");
      }
      pause_ms *= 2;
    }
  }

  Result<Final> Finish(const typename Act::GetResultResponse& r) {
    const auto state = static_cast<wire::GoalState>(r.status());
    const Status status = wire::FromWire(r.result().status());
    if (state == wire::GoalState::kAborted || !status.ok()) {
      return status.ok() ? Status::Internal("goal aborted without a reason") : status;
    }
    if (state != wire::GoalState::kSucceeded && state != wire::GoalState::kCanceled) {
      return Status::Internal("himmd answered get_result with goal state " +
                              std::string(wire::ToString(state)));
    }
    HIMM_ASSIGN_OR_RETURN(Final final, Act::Decode(r.result()));
    final.canceled = state == wire::GoalState::kCanceled;
    return final;
  }

  const ActionSite& site_;
  const ActionControl<Progress>& control_;
  wire::GoalId id_{};
  Mutex mu_;
  CondVar cv_;
  ActionService<typename Act::SendGoalRequest, typename Act::SendGoalRequestType,
                typename Act::SendGoalResponse, typename Act::SendGoalResponseType>
      send_goal_;
  ActionService<typename Act::GetResultRequest, typename Act::GetResultRequestType,
                typename Act::GetResultResponse, typename Act::GetResultResponseType>
      get_result_;
  ActionService<wire::CancelRequest, wire::CancelRequestType, wire::CancelResponse,
                wire::CancelResponseType>
      cancel_goal_;
  dds::DataReader* feedback_ = nullptr;
  std::atomic<int> feedback_matched_{0};
  Mutex feedback_mu_;  // one taker at a time, so that feedback is reported in order
};

}  // namespace himm::client::internal
