#include "himm/client/client.h"

#include <fastdds/rtps/common/WriteParams.h>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <deque>
#include <fastdds/dds/core/status/PublicationMatchedStatus.hpp>
#include <fastdds/dds/core/status/SubscriptionMatchedStatus.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/DataWriterListener.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/ContentFilteredTopic.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <functional>
#include <optional>
#include <random>
#include <semaphore>
#include <thread>
#include <tuple>
#include <type_traits>
#include <unordered_map>

#include "action_call.h"
#include "himm/common/clock.h"
#include "himm/common/mutex.h"
#include "himm/common/validation.h"
#include "himm/wire/checked_type.h"
#include "himm/wire/convert.h"
#include "himm/wire/dds.h"
#include "himm/wire/services.h"
#include "himm_msgs/msg/EventsPubSubTypes.h"

namespace himm::client {

namespace dds = eprosima::fastdds::dds;
namespace rtps = eprosima::fastrtps::rtps;
using ReturnCode_t = eprosima::fastrtps::types::ReturnCode_t;

namespace {

// " partition 'robots/tb4-02'" for messages; empty in the default partition.
std::string PartitionsText(const wire::DdsOptions& dds) {
  const std::vector<std::string> parts = wire::ClientPartitions(dds);
  return parts.empty() ? std::string() : " partition '" + parts.front() + "'";
}

// Pause before the n-th re-send of a call answered UNAVAILABLE: exponential, capped, with
// jitter between half and all of it.
int64_t BusyBackoffMs(const ClientOptions& o, int retries) {
  const int64_t base = std::max(1, o.retry_backoff_ms);
  const int64_t cap = std::max<int64_t>(base, o.max_retry_backoff_ms);
  const int64_t full = std::min(cap, base << std::min(retries, 20));
  thread_local std::minstd_rand rng(std::random_device{}());
  return full / 2 + static_cast<int64_t>(rng() % static_cast<uint64_t>(full / 2 + 1));
}

// What every requester offers the client: matching state and the retry/timeout sweep.
class RequesterBase {
 public:
  virtual ~RequesterBase() = default;
  virtual bool matched() const = 0;
  // Re-sends or fails overdue calls; returns the next time (ms) it needs to run.
  virtual int64_t Sweep(int64_t now_ms) = 0;
  virtual void Close() = 0;
};

struct Shared {
  std::string client_id;
  std::atomic<uint64_t> sent{0}, retries{0}, replies{0}, foreign{0}, late{0};
  std::atomic<uint64_t> next_request_id{1};
  ClientOptions options;
  Mutex match_mu;
  // Milliseconds on the client's monotonic clock (ClientOptions::clock).
  int64_t NowMs() const {
    return (options.clock != nullptr ? *options.clock : SystemClock()).MonotonicNs() / 1000000;
  }
  CondVar match_cv;
  CondVar* sweep_cv = nullptr;

  // Who answered the recent calls (the last kRecent, by request id): a second reply to one
  // of them from another participant is a second himmd answering, with its own memory.
  void NoteAnswer(uint64_t request_id, const rtps::GuidPrefix_t& server) {
    MutexLock lock(answer_mu);
    answered.emplace_back(request_id, server);
    if (answered.size() > kRecent) answered.pop_front();
  }
  void NoteLateAnswer(uint64_t request_id, const rtps::GuidPrefix_t& server) {
    MutexLock lock(answer_mu);
    for (const auto& [id, first] : answered) {
      if (id == request_id && first != server) ++from_other_servers;
    }
  }
  static constexpr size_t kRecent = 256;
  mutable Mutex answer_mu;
  std::deque<std::pair<uint64_t, rtps::GuidPrefix_t>> answered HIMM_GUARDED_BY(answer_mu);
  std::atomic<uint64_t> from_other_servers{0};
};

// The himmd the client's participant discovered (their announcements).
class ServerWatch final : public dds::DomainParticipantListener {
 public:
  void on_participant_discovery(dds::DomainParticipant* /*participant*/,
                                rtps::ParticipantDiscoveryInfo&& info) override {
    directory.Discovered(info);
  }
  wire::ServerDirectory directory;
};

// Sends requests of one service and routes its replies back to the waiting calls.
template <typename Svc>
class Requester final : public RequesterBase,
                        public dds::DataReaderListener,
                        public dds::DataWriterListener {
 public:
  using Request = typename Svc::Request;
  using Response = typename Svc::Response;
  using Callback = std::function<void(Result<Response>)>;

  explicit Requester(Shared& shared) : shared_(shared) {}

  Status Create(dds::DomainParticipant* p, dds::Publisher* pub, dds::Subscriber* sub) {
    participant_ = p;
    publisher_ = pub;
    subscriber_ = sub;
    dds::TypeSupport req_type(new typename Svc::RequestType());
    wire::CdrLimits reply_limits;
    reply_limits.max_bytes = shared_.options.max_reply_bytes;
    dds::TypeSupport rep_type(
        new wire::CheckedType<Response, typename Svc::ResponseType>(reply_limits));
    req_type.register_type(p);
    rep_type.register_type(p);
    req_topic_ = p->create_topic(wire::RequestTopic(Svc::kName), req_type.get_type_name(),
                                 dds::TOPIC_QOS_DEFAULT);
    rep_topic_ = p->create_topic(wire::ReplyTopic(Svc::kName), rep_type.get_type_name(),
                                 dds::TOPIC_QOS_DEFAULT);
    if (req_topic_ == nullptr || rep_topic_ == nullptr) {
      return Status::Internal("cannot create the topics of " + std::string(Svc::kName));
    }
    filtered_ =
        p->create_contentfilteredtopic("himm/" + std::string(Svc::kName) + "/" + shared_.client_id,
                                       rep_topic_, wire::kClientIdFilterExpression,
                                       {"'" + shared_.client_id + "'"}, wire::kClientIdFilterClass);
    if (filtered_ == nullptr) {
      return Status::Internal("cannot create the reply filter of " + std::string(Svc::kName));
    }
    reader_ = sub->create_datareader(filtered_, wire::ServiceReaderQos(), this);
    writer_ = pub->create_datawriter(req_topic_, wire::ServiceWriterQos(shared_.options.dds), this);
    if (reader_ != nullptr && writer_ != nullptr) return Status::Ok();
    const wire::SecurityOptions& sec = shared_.options.dds.security;
    if (!sec.enable) {
      return Status::Internal("cannot create the endpoints of " + std::string(Svc::kName));
    }
    // Under DDS Security the identity's permissions decide which services it may call:
    // the others fail at once, with the reason, instead of waiting for a server.
    const std::string where = PartitionsText(shared_.options.dds);
    denied_ = Status::PermissionDenied(
        "the identity " + sec.enclave + " may not call " + std::string(Svc::kName) +
        ": its DDS permissions do not grant " + wire::RequestTopic(Svc::kName) + " in" +
        (where.empty() ? " the default partition" : where) +
        " (deploy/security/roles.txt: admins may; or the identity was added for another "
        "dds.partition)");
    return Status::Ok();
  }

  void Close() override {
    if (reader_) reader_->set_listener(nullptr);
    if (writer_) writer_->set_listener(nullptr);
    std::unordered_map<uint64_t, Pending> orphans;
    {
      MutexLock lock(mu_);
      orphans.swap(pending_);
      closed_ = true;
    }
    for (auto& [id, p] : orphans) p.callback(Status(Code::kCancelled, "client closed"));
  }

  // A requester its permissions refuse counts as matched: there is nothing to wait for.
  bool matched() const override { return !denied_.ok() || (pub_matched_ > 0 && sub_matched_ > 0); }

  // Sends `request` and calls `callback` exactly once with the reply or the failure.
  void Send(Request request, int timeout_ms, Callback callback) {
    if (!denied_.ok()) {
      callback(denied_);
      return;
    }
    const int64_t now = shared_.NowMs();
    const int64_t deadline = now + timeout_ms;
    {
      MutexLock lock(shared_.match_mu);
      shared_.match_cv.WaitUntil(
          lock, std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms),
          [&] { return matched(); });
    }
    if (!matched()) {
      const auto& dds = shared_.options.dds;
      callback(Status::Unavailable("no himmd answers " + std::string(Svc::kName) +
                                   " on DDS domain " + std::to_string(dds.domain) +
                                   PartitionsText(dds) + " (waited " + std::to_string(timeout_ms) +
                                   " ms); is the server running?"));
      return;
    }
    request.header().client_id(shared_.client_id);
    request.header().request_id(shared_.next_request_id++);
    const uint64_t id = request.header().request_id();
    MutexLock lock(mu_);
    if (closed_) {
      lock.Unlock();
      callback(Status(Code::kCancelled, "client closed"));
      return;
    }
    Pending& p = pending_[id];
    p.request = std::move(request);
    p.callback = std::move(callback);
    p.deadline_ms = deadline;
    Transmit(p, now);
  }

  void on_publication_matched(dds::DataWriter*, const dds::PublicationMatchedStatus& s) override {
    {
      // Under the waiters' mutex, so that none checks the count and then misses the wake-up.
      MutexLock lock(shared_.match_mu);
      pub_matched_ = s.current_count;
    }
    shared_.match_cv.NotifyAll();
  }

  void on_subscription_matched(dds::DataReader*, const dds::SubscriptionMatchedStatus& s) override {
    {
      MutexLock lock(shared_.match_mu);
      sub_matched_ = s.current_count;
    }
    shared_.match_cv.NotifyAll();
  }

  void on_data_available(dds::DataReader* reader) override {
    while (true) {
      Response response;
      dds::SampleInfo info;
      if (reader->take_next_sample(&response, &info) != ReturnCode_t::RETCODE_OK) break;
      if (!info.valid_data) continue;
      const Status decoded = wire::TakeDecodeError();
      if (response.header().client_id() != shared_.client_id) {
        ++shared_.foreign;
        continue;
      }
      const rtps::GuidPrefix_t server = info.sample_identity.writer_guid().guidPrefix;
      Callback done;
      std::optional<Result<Response>> result;
      {
        MutexLock lock(mu_);
        auto it = pending_.find(response.header().request_id());
        if (it == pending_.end()) {  // a late reply to a call already answered
          ++shared_.late;
          shared_.NoteLateAnswer(response.header().request_id(), server);
          continue;
        }
        Pending& p = it->second;
        if (info.related_sample_identity != rtps::SampleIdentity::unknown() &&
            !p.Sent(info.related_sample_identity)) {
          continue;  // same ids but not a reply to any of our sends: not ours
        }
        const Status status =
            decoded.ok()
                ? wire::FromWire(response.status())
                : Status::DataLoss("himmd's reply could not be decoded: " + decoded.message());
        const int64_t now = shared_.NowMs();
        if (status.code() == Code::kUnavailable && shared_.options.retry_unavailable) {
          const int64_t pause = BusyBackoffMs(shared_.options, p.busy_replies++);
          if (now + pause < p.deadline_ms) {
            p.resend_at_ms = now + pause;
            if (shared_.sweep_cv) shared_.sweep_cv->NotifyOne();
            continue;
          }
        }
        if (status.ok()) {
          result.emplace(std::move(response));
        } else {
          result.emplace(status);
        }
        done = std::move(p.callback);
        pending_.erase(it);
        ++shared_.replies;
        shared_.NoteAnswer(response.header().request_id(), server);
      }
      done(std::move(*result));
    }
  }

  int64_t Sweep(int64_t now) override {
    std::vector<Callback> expired;
    int64_t next = now + 1000;
    {
      MutexLock lock(mu_);
      for (auto it = pending_.begin(); it != pending_.end();) {
        Pending& p = it->second;
        if (now >= p.deadline_ms) {
          expired.push_back(std::move(p.callback));
          it = pending_.erase(it);
          continue;
        }
        if ((p.resend_at_ms != 0 && now >= p.resend_at_ms) ||
            (p.resend_at_ms == 0 && now >= p.attempt_deadline_ms && p.attempts < MaxAttempts())) {
          Transmit(p, now);
        }
        next = std::min(next, p.deadline_ms);
        if (p.resend_at_ms != 0) next = std::min(next, p.resend_at_ms);
        if (p.attempts < MaxAttempts()) next = std::min(next, p.attempt_deadline_ms);
        ++it;
      }
    }
    for (auto& cb : expired) {
      cb(Status::DeadlineExceeded("no reply from himmd to " + std::string(Svc::kName) +
                                  " within the deadline (" + std::to_string(MaxAttempts()) +
                                  " attempts)"));
    }
    return next;
  }

 private:
  struct Pending {
    Request request;
    Callback callback;
    int attempts = 0;      // sends that waited for a reply that did not come
    int sends = 0;         // all sends
    int busy_replies = 0;  // UNAVAILABLE answers so far
    int64_t deadline_ms = 0;
    int64_t attempt_deadline_ms = 0;
    int64_t resend_at_ms = 0;
    std::vector<rtps::SampleIdentity> sent;

    bool Sent(const rtps::SampleIdentity& id) const {
      return std::ranges::any_of(
          sent, [&](const auto& s) { return s.sequence_number() == id.sequence_number(); });
    }
  };

  int MaxAttempts() const { return std::max(1, shared_.options.max_attempts); }

  // Writes the request once more: a first send, a re-send after a lost reply (counted in
  // attempts), or after an UNAVAILABLE answer (resend_at_ms set; not counted, the server is
  // there).
  void Transmit(Pending& p, int64_t now) HIMM_REQUIRES(mu_) {
    if (p.resend_at_ms == 0) ++p.attempts;
    p.resend_at_ms = 0;
    const int64_t left = p.deadline_ms - now;
    p.attempt_deadline_ms = now + left / std::max(1, MaxAttempts() - p.attempts + 1);
    p.request.header().deadline_ms(static_cast<uint32_t>(std::max<int64_t>(1, left)));
    rtps::WriteParams params;
    // Like rmw_fastrtps: tell the server which reader the reply is for.
    params.related_sample_identity().writer_guid(reader_->guid());
    if (writer_->write(&p.request, params)) p.sent.push_back(params.sample_identity());
    ++shared_.sent;
    if (++p.sends > 1) ++shared_.retries;
  }

  Shared& shared_;
  dds::DomainParticipant* participant_ = nullptr;
  dds::Publisher* publisher_ = nullptr;
  dds::Subscriber* subscriber_ = nullptr;
  dds::Topic* req_topic_ = nullptr;
  dds::Topic* rep_topic_ = nullptr;
  dds::ContentFilteredTopic* filtered_ = nullptr;
  dds::DataReader* reader_ = nullptr;
  dds::DataWriter* writer_ = nullptr;
  Status denied_;  // set once by Create when the permissions refuse this service
  std::atomic<int> pub_matched_{0};
  std::atomic<int> sub_matched_{0};
  Mutex mu_;
  std::unordered_map<uint64_t, Pending> pending_ HIMM_GUARDED_BY(mu_);
  bool closed_ HIMM_GUARDED_BY(mu_) = false;
};

// Client::WatchEvents: a TRANSIENT_LOCAL reader of the change-event topic.
class EventReader final : public EventWatch, public dds::DataReaderListener {
 public:
  using OnEvent = std::function<void(const MemoryEvent&)>;
  // `dropped`: the client's count of event samples its type support dropped.
  EventReader(dds::Subscriber* sub, OnEvent on_event, const std::atomic<uint64_t>& dropped)
      : subscriber_(sub), on_event_(std::move(on_event)), dropped_(dropped) {}

  ~EventReader() override {
    if (reader_ == nullptr) return;
    reader_->set_listener(nullptr);
    subscriber_->delete_datareader(reader_);
  }

  // `topic`: the client's change-event topic, registered with a CheckedType.
  Status Create(dds::Topic* topic) {
    reader_ =
        subscriber_->create_datareader(topic, wire::TopicReaderQos(wire::kEventHistoryDepth), this);
    if (reader_ == nullptr) {
      return Status::PermissionDenied(
          "cannot subscribe to " + std::string(wire::kEventTopic) +
          " (under DDS Security the identity's permissions must grant it)");
    }
    return Status::Ok();
  }

  void on_data_available(dds::DataReader* reader) override {
    himm_msgs::msg::MemoryEvent sample;
    dds::SampleInfo info;
    while (reader->take_next_sample(&sample, &info) == ReturnCode_t::RETCODE_OK) {
      if (!info.valid_data) continue;
      auto event = wire::FromWire(sample);
      if (!event.ok()) {
        ++unreadable_;
        continue;
      }
      ++received_;
      on_event_(*event);
    }
  }

  uint64_t received() const override { return received_.load(); }
  uint64_t unreadable() const override { return unreadable_.load() + dropped_.load(); }

 private:
  dds::Subscriber* subscriber_;
  OnEvent on_event_;
  const std::atomic<uint64_t>& dropped_;
  dds::DataReader* reader_ = nullptr;
  std::atomic<uint64_t> received_{0};
  std::atomic<uint64_t> unreadable_{0};
};

}  // namespace

// One requester per service of wire::AllServices.
template <typename Services>
struct RequesterTuple;
template <typename... Svcs>
struct RequesterTuple<std::tuple<Svcs...>> {
  using type = std::tuple<std::unique_ptr<Requester<Svcs>>...>;
};

struct Client::Impl {
  Shared shared;
  ServerWatch server_watch;  // outlives the participant, deleted in ~Client
  dds::DomainParticipant* participant = nullptr;
  dds::Publisher* publisher = nullptr;
  dds::Subscriber* subscriber = nullptr;
  // WatchEvents: one topic for every watch, made by the first.
  Mutex events_mu;
  dds::Topic* event_topic HIMM_GUARDED_BY(events_mu) = nullptr;
  std::atomic<uint64_t> unreadable_events{0};
  RequesterTuple<wire::AllServices>::type requesters;
  std::vector<RequesterBase*> all;

  std::unique_ptr<std::counting_semaphore<>> window;
  Mutex sweep_mu;
  CondVar sweep_cv;
  bool stopping HIMM_GUARDED_BY(sweep_mu) = false;
  std::thread sweeper;

  // Creates every service's requester.
  Status CreateRequesters(dds::Publisher* pub, dds::Subscriber* sub) {
    Status status;
    std::apply(
        [&](auto&... r) {
          auto create = [&](auto& slot) {
            using R = typename std::remove_reference_t<decltype(slot)>::element_type;
            if (!status.ok()) return;
            slot = std::make_unique<R>(shared);
            status = slot->Create(participant, pub, sub);
            all.push_back(slot.get());
          };
          (create(r), ...);
        },
        requesters);
    return status;
  }

  template <typename Svc>
  Requester<Svc>& Of() {
    return *std::get<std::unique_ptr<Requester<Svc>>>(requesters);
  }

  int Timeout(const CallOptions& c) const {
    return c.timeout_ms > 0 ? c.timeout_ms : shared.options.default_timeout_ms;
  }

  // Encodes `query`, sends it and calls `done` once with the decoded reply or the failure.
  template <typename Svc, typename Done>
  void Start(const typename Svc::Query& query, const CallOptions& call, Done done) {
    typename Svc::Request request;
    Svc::Encode(query, &request);
    Of<Svc>().Send(std::move(request), Timeout(call),
                   [done = std::move(done)](Result<typename Svc::Response> res) mutable {
                     if (!res.ok()) {
                       done(Result<typename Svc::Reply>(res.status()));
                     } else {
                       done(Svc::Decode(std::move(res).value()));
                     }
                   });
    sweep_cv.NotifyOne();
  }

  // Sends and waits: the decoded reply, or the failure.
  template <typename Svc>
  Result<typename Svc::Reply> Call(const typename Svc::Query& query, const CallOptions& call) {
    auto promise = std::make_shared<std::promise<Result<typename Svc::Reply>>>();
    auto future = promise->get_future();
    Start<Svc>(query, call,
               [promise](Result<typename Svc::Reply> r) { promise->set_value(std::move(r)); });
    return future.get();
  }

  void SweepLoop() {
    MutexLock lock(sweep_mu);
    while (!stopping) {
      lock.Unlock();
      const int64_t now = shared.NowMs();
      int64_t next = now + 50;
      for (auto* r : all) next = std::min(next, r->Sweep(now));
      lock.Lock();
      const int64_t wait = std::clamp<int64_t>(next - shared.NowMs(), 1, 50);
      sweep_cv.WaitFor(lock, std::chrono::milliseconds(wait));
    }
  }
};

Client::Client(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

Client::~Client() {
  {
    MutexLock lock(impl_->sweep_mu);
    impl_->stopping = true;
  }
  impl_->sweep_cv.NotifyAll();
  if (impl_->sweeper.joinable()) impl_->sweeper.join();
  for (auto* r : impl_->all) r->Close();
  if (impl_->event_topic != nullptr) impl_->participant->delete_topic(impl_->event_topic);
  wire::DeleteParticipant(impl_->participant);
}

Result<std::unique_ptr<Client>> Client::Connect(const ClientOptions& options) {
  auto impl = std::make_unique<Impl>();
  impl->shared.options = options;
  impl->shared.client_id = options.client_id.empty() ? RandomId("cl-") : options.client_id;
  impl->shared.sweep_cv = &impl->sweep_cv;
  HIMM_RETURN_IF_ERROR(ValidateClientId(impl->shared.client_id, "client_id", {}));
  HIMM_ASSIGN_OR_RETURN(impl->participant, wire::CreateParticipant(
                                               options.dds, "himm-client " + impl->shared.client_id,
                                               &impl->server_watch));
  std::unique_ptr<Client> client(new Client(std::move(impl)));
  Impl& s = *client->impl_;
  dds::PublisherQos pub_qos = dds::PUBLISHER_QOS_DEFAULT;
  dds::SubscriberQos sub_qos = dds::SUBSCRIBER_QOS_DEFAULT;
  wire::SetPartitions(wire::ClientPartitions(options.dds), pub_qos, sub_qos);
  auto* pub = s.participant->create_publisher(pub_qos);
  auto* sub = s.participant->create_subscriber(sub_qos);
  if (pub == nullptr || sub == nullptr) return Status::Internal("cannot create DDS publisher");
  s.publisher = pub;
  s.subscriber = sub;
  HIMM_RETURN_IF_ERROR(s.CreateRequesters(pub, sub));
  s.window = std::make_unique<std::counting_semaphore<>>(static_cast<std::ptrdiff_t>(
      std::clamp<size_t>(options.ingest_window, 1, wire::kServiceHistoryDepth)));
  s.sweeper = std::thread([&s] { s.SweepLoop(); });
  return client;
}

Result<std::unique_ptr<EventWatch>> Client::WatchEvents(
    std::function<void(const MemoryEvent&)> on_event) {
  Impl& s = *impl_;
  dds::Topic* topic = nullptr;
  {
    MutexLock lock(s.events_mu);
    if (s.event_topic == nullptr) {
      wire::CdrLimits limits;
      limits.max_bytes = s.shared.options.max_reply_bytes;
      dds::TypeSupport type(
          new wire::CheckedType<himm_msgs::msg::MemoryEvent, himm_msgs::msg::MemoryEventPubSubType>(
              limits, [&s](const Status&) { ++s.unreadable_events; }));
      type.register_type(s.participant);
      s.event_topic = s.participant->create_topic(wire::kEventTopic, type.get_type_name(),
                                                  dds::TOPIC_QOS_DEFAULT);
      if (s.event_topic == nullptr) {
        return Status::Internal("cannot create the change-event topic");
      }
    }
    topic = s.event_topic;
  }
  auto watch =
      std::make_unique<EventReader>(s.subscriber, std::move(on_event), s.unreadable_events);
  HIMM_RETURN_IF_ERROR(watch->Create(topic));
  return std::unique_ptr<EventWatch>(std::move(watch));
}

const std::string& Client::client_id() const { return impl_->shared.client_id; }

ClientStats Client::stats() const {
  const Shared& s = impl_->shared;
  return {s.sent.load(),    s.retries.load(), s.replies.load(),
          s.foreign.load(), s.late.load(),    s.from_other_servers.load()};
}

std::vector<ServerIdentity> Client::ServersSeen() const {
  auto found = impl_->server_watch.directory.InPartition(impl_->shared.options.dds.partition);
  std::sort(found.begin(), found.end(), [](const auto& a, const auto& b) {
    return std::tie(a.started_ns, a.host, a.pid) < std::tie(b.started_ns, b.host, b.pid);
  });
  std::vector<ServerIdentity> out;
  for (auto& a : found) out.push_back({std::move(a.host), a.pid, std::move(a.database)});
  return out;
}

Status Client::WaitForServer(int timeout_ms) {
  MutexLock lock(impl_->shared.match_mu);
  const bool ok = impl_->shared.match_cv.WaitFor(
      lock, std::chrono::milliseconds(timeout_ms), [&]() HIMM_REQUIRES(impl_->shared.match_mu) {
        return std::ranges::all_of(impl_->all, [](const RequesterBase* r) { return r->matched(); });
      });
  if (ok) return Status::Ok();
  const auto& dds = impl_->shared.options.dds;
  const auto [matched, all] = MatchedServices();
  return Status::Unavailable("no himmd found on DDS domain " + std::to_string(dds.domain) +
                             PartitionsText(dds) + " within " + std::to_string(timeout_ms) +
                             " ms (" + std::to_string(matched) + " of " + std::to_string(all) +
                             " services matched)");
}

std::pair<size_t, size_t> Client::MatchedServices() const {
  const auto matched =
      std::ranges::count_if(impl_->all, [](const RequesterBase* r) { return r->matched(); });
  return {static_cast<size_t>(matched), impl_->all.size()};
}

// Every call below is one service of himm/wire/services.h through Impl::Call.

Result<BeginResult> Client::BeginEpisode(const Episode& episode, CallOptions call) {
  // The client picks the id, so that a retried BeginEpisode is recognised as a duplicate.
  if (!episode.episode_id.empty()) return impl_->Call<wire::BeginEpisodeService>(episode, call);
  Episode named = episode;
  named.episode_id = RandomId("ep-");
  return impl_->Call<wire::BeginEpisodeService>(named, call);
}

Result<bool> Client::EndEpisode(const std::string& episode_id, const Outcome& outcome,
                                int64_t end_ns, CallOptions call) {
  const int64_t end = end_ns == 0 ? SystemClock().NowNs() : end_ns;
  return impl_->Call<wire::EndEpisodeService>({episode_id, outcome, end}, call);
}

Result<IngestResult> Client::Ingest(const Observation& obs, CallOptions call) {
  return IngestAsync(obs, call).get();
}

std::future<Result<IngestResult>> Client::IngestAsync(const Observation& obs, CallOptions call) {
  impl_->window->acquire();
  auto promise = std::make_shared<std::promise<Result<IngestResult>>>();
  auto future = promise->get_future();
  impl_->Start<wire::IngestObservationService>(
      obs, call, [promise, window = impl_->window.get()](Result<IngestResult> r) {
        window->release();
        promise->set_value(std::move(r));
      });
  return future;
}

Result<Episode> Client::GetEpisode(const std::string& episode_id, CallOptions call) {
  return impl_->Call<wire::GetEpisodeService>(episode_id, call);
}

Result<EpisodePage> Client::ListEpisodes(const EpisodeFilter& filter, CallOptions call) {
  return impl_->Call<wire::ListEpisodesService>(filter, call);
}

Result<StoredObservation> Client::GetObservation(const std::string& episode_id, uint32_t step,
                                                 bool include_images, bool at_or_after,
                                                 CallOptions call) {
  return impl_->Call<wire::GetObservationService>({episode_id, step, include_images, at_or_after},
                                                  call);
}

Result<uint32_t> Client::DeleteEpisode(const std::string& episode_id, CallOptions call) {
  return impl_->Call<wire::DeleteEpisodeService>(episode_id, call);
}

Result<BackupResult> Client::BackupDatabase(const std::string& path, CallOptions call) {
  return impl_->Call<wire::BackupDatabaseService>(path, call);
}

Result<ServerInfo> Client::ServerStatus(bool check_integrity, CallOptions call) {
  return impl_->Call<wire::ServerStatusService>(check_integrity, call);
}

Result<MapView> Client::GetMap(const std::string& episode_id, const MapRequest& request,
                               CallOptions call) {
  return impl_->Call<wire::GetMapService>({episode_id, request}, call);
}

Result<ObjectList> Client::ListObjects(const ObjectFilter& filter, CallOptions call) {
  return impl_->Call<wire::ListObjectsService>(filter, call);
}

Result<ObjectHistory> Client::GetObject(int64_t object_id, bool include_png, CallOptions call) {
  return impl_->Call<wire::GetObjectService>({object_id, include_png}, call);
}

Result<Decomposition> Client::Decompose(const std::string& text, CallOptions call) {
  return impl_->Call<wire::DecomposeService>(text, call);
}

Result<GoalQueryResult> Client::QueryRegions(const GoalQuery& query, CallOptions call) {
  return impl_->Call<wire::QueryRegionsService>(query, call);
}

Result<RecallResult> Client::Recall(const RecallQuery& query, CallOptions call) {
  return impl_->Call<wire::RecallService>(query, call);
}

Result<PruneResult> Client::PruneFrontiers(const PruneQuery& query, CallOptions call) {
  return impl_->Call<wire::PruneFrontiersService>(query, call);
}

Result<ExtractionResult> Client::ExtractRules(const std::string& episode_id, CallOptions call) {
  return impl_->Call<wire::ExtractRulesService>(episode_id, call);
}

Result<ExtractionRecord> Client::GetExtraction(const std::string& episode_id, CallOptions call) {
  return impl_->Call<wire::GetExtractionService>(episode_id, call);
}

Result<RuleQueryResult> Client::QueryRules(const RuleQuery& query, CallOptions call) {
  return impl_->Call<wire::QueryRulesService>(query, call);
}

Result<std::vector<Rule>> Client::ListRules(const std::string& category, const std::string& key,
                                            CallOptions call) {
  return impl_->Call<wire::ListRulesService>({category, key}, call);
}

Result<Rule> Client::GetRule(const std::string& rule_id, CallOptions call) {
  return impl_->Call<wire::GetRuleService>(rule_id, call);
}

Result<bool> Client::DeleteRule(const std::string& rule_id, CallOptions call) {
  return impl_->Call<wire::DeleteRuleService>(rule_id, call);
}

Result<uint32_t> Client::ImportRules(const std::vector<Rule>& rules, CallOptions call) {
  HIMM_ASSIGN_OR_RETURN(ImportResult r, impl_->Call<wire::ImportRulesService>(rules, call));
  return r.added;
}

// The actions of himm/wire/actions.h, each one goal through internal::ActionCall.

Result<DistillResult> Client::DistillRules(const DistillGoal& goal,
                                           const ActionControl<DistillProgress>& control,
                                           CallOptions call) {
  const internal::ActionSite site{impl_->participant, impl_->publisher, impl_->subscriber,
                                  &impl_->shared.options};
  internal::ActionCall<wire::DistillRulesAction> action(site, control);
  return action.Run(goal, impl_->Timeout(call));
}

Result<ImportProgress> Client::ImportRuleSet(const std::vector<Rule>& rules,
                                             const ActionControl<ImportProgress>& control,
                                             CallOptions call) {
  const internal::ActionSite site{impl_->participant, impl_->publisher, impl_->subscriber,
                                  &impl_->shared.options};
  internal::ActionCall<wire::ImportRuleSetAction> action(site, control);
  HIMM_ASSIGN_OR_RETURN(ImportProgress done, action.Run(rules, impl_->Timeout(call)));
  done.total = static_cast<uint32_t>(rules.size());
  return done;
}

}  // namespace himm::client
