#include "himm/client/client.h"

#include <fastdds/rtps/common/WriteParams.h>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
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
#include <mutex>
#include <random>
#include <semaphore>
#include <thread>
#include <unordered_map>

#include "himm/common/clock.h"
#include "himm/common/validation.h"
#include "himm/wire/checked_type.h"
#include "himm/wire/convert.h"
#include "himm/wire/services.h"

namespace himm::client {

namespace dds = eprosima::fastdds::dds;
namespace rtps = eprosima::fastrtps::rtps;
using ReturnCode_t = eprosima::fastrtps::types::ReturnCode_t;

namespace {

int64_t NowMs() { return SystemClock().MonotonicNs() / 1000000; }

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
  std::mutex match_mu;
  std::condition_variable match_cv;
  std::condition_variable* sweep_cv = nullptr;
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
    writer_ = pub->create_datawriter(req_topic_, wire::ServiceWriterQos(), this);
    if (reader_ == nullptr || writer_ == nullptr) {
      return Status::Internal("cannot create the endpoints of " + std::string(Svc::kName));
    }
    return Status::Ok();
  }

  void Close() override {
    if (reader_) reader_->set_listener(nullptr);
    if (writer_) writer_->set_listener(nullptr);
    std::unordered_map<uint64_t, Pending> orphans;
    {
      std::lock_guard lock(mu_);
      orphans.swap(pending_);
      closed_ = true;
    }
    for (auto& [id, p] : orphans) p.callback(Status(Code::kCancelled, "client closed"));
  }

  bool matched() const override { return pub_matched_ > 0 && sub_matched_ > 0; }

  // Sends `request` and calls `callback` exactly once with the reply or the failure.
  void Send(Request request, int timeout_ms, Callback callback) {
    const int64_t now = NowMs();
    const int64_t deadline = now + timeout_ms;
    {
      std::unique_lock lock(shared_.match_mu);
      shared_.match_cv.wait_until(
          lock, std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms),
          [&] { return matched(); });
    }
    if (!matched()) {
      const auto& dds = shared_.options.dds;
      callback(Status::Unavailable(
          "no himmd answers " + std::string(Svc::kName) + " on DDS domain " +
          std::to_string(dds.domain) +
          (dds.partition.empty() ? "" : " partition '" + dds.partition + "'") + " (waited " +
          std::to_string(timeout_ms) + " ms); is the server running?"));
      return;
    }
    request.header().client_id(shared_.client_id);
    request.header().request_id(shared_.next_request_id++);
    const uint64_t id = request.header().request_id();
    std::unique_lock lock(mu_);
    if (closed_) {
      lock.unlock();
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
      std::lock_guard lock(shared_.match_mu);
      pub_matched_ = s.current_count;
    }
    shared_.match_cv.notify_all();
  }

  void on_subscription_matched(dds::DataReader*, const dds::SubscriptionMatchedStatus& s) override {
    {
      std::lock_guard lock(shared_.match_mu);
      sub_matched_ = s.current_count;
    }
    shared_.match_cv.notify_all();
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
      Callback done;
      Result<Response> result = Status::Ok();
      {
        std::lock_guard lock(mu_);
        auto it = pending_.find(response.header().request_id());
        if (it == pending_.end()) {  // a late reply to a call already answered
          ++shared_.late;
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
        const int64_t now = NowMs();
        if (status.code() == Code::kUnavailable && shared_.options.retry_unavailable) {
          const int64_t pause = BusyBackoffMs(shared_.options, p.busy_replies++);
          if (now + pause < p.deadline_ms) {
            p.resend_at_ms = now + pause;
            if (shared_.sweep_cv) shared_.sweep_cv->notify_one();
            continue;
          }
        }
        if (status.ok()) {
          result = std::move(response);
        } else {
          result = status;
        }
        done = std::move(p.callback);
        pending_.erase(it);
        ++shared_.replies;
      }
      done(std::move(result));
    }
  }

  int64_t Sweep(int64_t now) override {
    std::vector<Callback> expired;
    int64_t next = now + 1000;
    {
      std::lock_guard lock(mu_);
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
  // there). Caller holds mu_.
  void Transmit(Pending& p, int64_t now) {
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
  std::atomic<int> pub_matched_{0};
  std::atomic<int> sub_matched_{0};
  std::mutex mu_;
  std::unordered_map<uint64_t, Pending> pending_;  // GUARDED_BY(mu_)
  bool closed_ = false;                            // GUARDED_BY(mu_)
};

}  // namespace

struct Client::Impl {
  Shared shared;
  dds::DomainParticipant* participant = nullptr;
  std::vector<std::unique_ptr<RequesterBase>> all;
  Requester<wire::BeginEpisodeService>* begin = nullptr;
  Requester<wire::EndEpisodeService>* end = nullptr;
  Requester<wire::GetEpisodeService>* get_episode = nullptr;
  Requester<wire::ListEpisodesService>* list = nullptr;
  Requester<wire::DeleteEpisodeService>* del = nullptr;
  Requester<wire::IngestObservationService>* ingest = nullptr;
  Requester<wire::GetObservationService>* get_obs = nullptr;
  Requester<wire::ServerStatusService>* status = nullptr;
  Requester<wire::GetMapService>* map = nullptr;
  Requester<wire::DecomposeService>* decompose = nullptr;
  Requester<wire::QueryRegionsService>* query_regions = nullptr;
  Requester<wire::RecallService>* recall = nullptr;
  Requester<wire::PruneFrontiersService>* prune = nullptr;
  Requester<wire::ExtractRulesService>* extract_rules = nullptr;
  Requester<wire::QueryRulesService>* query_rules = nullptr;
  Requester<wire::ListRulesService>* list_rules = nullptr;
  Requester<wire::DeleteRuleService>* delete_rule = nullptr;
  Requester<wire::ImportRulesService>* import_rules = nullptr;

  std::unique_ptr<std::counting_semaphore<>> window;
  std::mutex sweep_mu;
  std::condition_variable sweep_cv;
  bool stopping = false;  // GUARDED_BY(sweep_mu)
  std::thread sweeper;

  template <typename Svc>
  Result<Requester<Svc>*> Add(dds::Publisher* pub, dds::Subscriber* sub) {
    auto r = std::make_unique<Requester<Svc>>(shared);
    HIMM_RETURN_IF_ERROR(r->Create(participant, pub, sub));
    auto* raw = r.get();
    all.push_back(std::move(r));
    return raw;
  }

  int Timeout(const CallOptions& c) const {
    return c.timeout_ms > 0 ? c.timeout_ms : shared.options.default_timeout_ms;
  }

  // Sends and waits: the reply with an OK status, or the failure.
  template <typename Svc>
  Result<typename Svc::Response> Call(Requester<Svc>* r, typename Svc::Request req,
                                      const CallOptions& call) {
    auto promise = std::make_shared<std::promise<Result<typename Svc::Response>>>();
    auto future = promise->get_future();
    r->Send(std::move(req), Timeout(call),
            [promise](Result<typename Svc::Response> res) { promise->set_value(std::move(res)); });
    sweep_cv.notify_one();
    return future.get();
  }

  void SweepLoop() {
    std::unique_lock lock(sweep_mu);
    while (!stopping) {
      lock.unlock();
      const int64_t now = NowMs();
      int64_t next = now + 50;
      for (auto& r : all) next = std::min(next, r->Sweep(now));
      lock.lock();
      const int64_t wait = std::clamp<int64_t>(next - NowMs(), 1, 50);
      sweep_cv.wait_for(lock, std::chrono::milliseconds(wait));
    }
  }
};

Client::Client(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

Client::~Client() {
  {
    std::lock_guard lock(impl_->sweep_mu);
    impl_->stopping = true;
  }
  impl_->sweep_cv.notify_all();
  if (impl_->sweeper.joinable()) impl_->sweeper.join();
  for (auto& r : impl_->all) r->Close();
  wire::DeleteParticipant(impl_->participant);
}

Result<std::unique_ptr<Client>> Client::Connect(const ClientOptions& options) {
  auto impl = std::make_unique<Impl>();
  impl->shared.options = options;
  impl->shared.client_id = options.client_id.empty() ? RandomId("cl-") : options.client_id;
  impl->shared.sweep_cv = &impl->sweep_cv;
  HIMM_RETURN_IF_ERROR(ValidateId(impl->shared.client_id, "client_id", {}));
  HIMM_ASSIGN_OR_RETURN(
      impl->participant,
      wire::CreateParticipant(options.dds, "himm-client " + impl->shared.client_id));
  std::unique_ptr<Client> client(new Client(std::move(impl)));
  Impl& s = *client->impl_;
  dds::PublisherQos pub_qos = dds::PUBLISHER_QOS_DEFAULT;
  dds::SubscriberQos sub_qos = dds::SUBSCRIBER_QOS_DEFAULT;
  if (!options.dds.partition.empty()) {
    pub_qos.partition().push_back(options.dds.partition.c_str());
    sub_qos.partition().push_back(options.dds.partition.c_str());
  }
  auto* pub = s.participant->create_publisher(pub_qos);
  auto* sub = s.participant->create_subscriber(sub_qos);
  if (pub == nullptr || sub == nullptr) return Status::Internal("cannot create DDS publisher");
  HIMM_ASSIGN_OR_RETURN(s.begin, s.Add<wire::BeginEpisodeService>(pub, sub));
  HIMM_ASSIGN_OR_RETURN(s.end, s.Add<wire::EndEpisodeService>(pub, sub));
  HIMM_ASSIGN_OR_RETURN(s.get_episode, s.Add<wire::GetEpisodeService>(pub, sub));
  HIMM_ASSIGN_OR_RETURN(s.list, s.Add<wire::ListEpisodesService>(pub, sub));
  HIMM_ASSIGN_OR_RETURN(s.del, s.Add<wire::DeleteEpisodeService>(pub, sub));
  HIMM_ASSIGN_OR_RETURN(s.ingest, s.Add<wire::IngestObservationService>(pub, sub));
  HIMM_ASSIGN_OR_RETURN(s.get_obs, s.Add<wire::GetObservationService>(pub, sub));
  HIMM_ASSIGN_OR_RETURN(s.status, s.Add<wire::ServerStatusService>(pub, sub));
  HIMM_ASSIGN_OR_RETURN(s.map, s.Add<wire::GetMapService>(pub, sub));
  HIMM_ASSIGN_OR_RETURN(s.decompose, s.Add<wire::DecomposeService>(pub, sub));
  HIMM_ASSIGN_OR_RETURN(s.query_regions, s.Add<wire::QueryRegionsService>(pub, sub));
  HIMM_ASSIGN_OR_RETURN(s.recall, s.Add<wire::RecallService>(pub, sub));
  HIMM_ASSIGN_OR_RETURN(s.prune, s.Add<wire::PruneFrontiersService>(pub, sub));
  HIMM_ASSIGN_OR_RETURN(s.extract_rules, s.Add<wire::ExtractRulesService>(pub, sub));
  HIMM_ASSIGN_OR_RETURN(s.query_rules, s.Add<wire::QueryRulesService>(pub, sub));
  HIMM_ASSIGN_OR_RETURN(s.list_rules, s.Add<wire::ListRulesService>(pub, sub));
  HIMM_ASSIGN_OR_RETURN(s.delete_rule, s.Add<wire::DeleteRuleService>(pub, sub));
  HIMM_ASSIGN_OR_RETURN(s.import_rules, s.Add<wire::ImportRulesService>(pub, sub));
  s.window = std::make_unique<std::counting_semaphore<>>(static_cast<std::ptrdiff_t>(
      std::clamp<size_t>(options.ingest_window, 1, wire::kServiceHistoryDepth)));
  s.sweeper = std::thread([&s] { s.SweepLoop(); });
  return client;
}

const std::string& Client::client_id() const { return impl_->shared.client_id; }

ClientStats Client::stats() const {
  const Shared& s = impl_->shared;
  return {s.sent.load(), s.retries.load(), s.replies.load(), s.foreign.load(), s.late.load()};
}

Status Client::WaitForServer(int timeout_ms) {
  std::unique_lock lock(impl_->shared.match_mu);
  const bool ok = impl_->shared.match_cv.wait_for(lock, std::chrono::milliseconds(timeout_ms), [&] {
    for (const auto& r : impl_->all) {
      if (!r->matched()) return false;
    }
    return true;
  });
  if (ok) return Status::Ok();
  const auto& dds = impl_->shared.options.dds;
  return Status::Unavailable("no himmd found on DDS domain " + std::to_string(dds.domain) +
                             (dds.partition.empty() ? "" : " partition '" + dds.partition + "'") +
                             " within " + std::to_string(timeout_ms) + " ms");
}

Result<BeginResult> Client::BeginEpisode(const Episode& episode, CallOptions call) {
  wire::BeginEpisodeService::Request req;
  Episode e = episode;
  // The client picks the id, so that a retried BeginEpisode is recognised as a duplicate.
  if (e.episode_id.empty()) e.episode_id = RandomId("ep-");
  wire::ToWire(e, &req.episode());
  HIMM_ASSIGN_OR_RETURN(auto rep, impl_->Call(impl_->begin, std::move(req), call));
  return BeginResult{rep.episode_id(), rep.duplicate()};
}

Result<bool> Client::EndEpisode(const std::string& episode_id, const Outcome& outcome,
                                int64_t end_ns, CallOptions call) {
  wire::EndEpisodeService::Request req;
  req.episode_id(episode_id);
  req.end_ns(end_ns == 0 ? SystemClock().NowNs() : end_ns);
  wire::ToWire(outcome, &req.outcome());
  HIMM_ASSIGN_OR_RETURN(auto rep, impl_->Call(impl_->end, std::move(req), call));
  return rep.duplicate();
}

Result<IngestResult> Client::Ingest(const Observation& obs, CallOptions call) {
  return IngestAsync(obs, call).get();
}

std::future<Result<IngestResult>> Client::IngestAsync(const Observation& obs, CallOptions call) {
  impl_->window->acquire();
  wire::IngestObservationService::Request req;
  wire::ToWire(obs, &req.observation());
  auto promise = std::make_shared<std::promise<Result<IngestResult>>>();
  auto future = promise->get_future();
  auto* window = impl_->window.get();
  impl_->ingest->Send(std::move(req), impl_->Timeout(call),
                      [promise, window](Result<wire::IngestObservationService::Response> res) {
                        window->release();
                        if (!res.ok()) {
                          promise->set_value(res.status());
                        } else {
                          promise->set_value(IngestResult{
                              static_cast<int64_t>(res->observation_id()), res->duplicate()});
                        }
                      });
  impl_->sweep_cv.notify_one();
  return future;
}

Result<Episode> Client::GetEpisode(const std::string& episode_id, CallOptions call) {
  wire::GetEpisodeService::Request req;
  req.episode_id(episode_id);
  HIMM_ASSIGN_OR_RETURN(auto rep, impl_->Call(impl_->get_episode, std::move(req), call));
  return wire::FromWire(rep.episode());
}

Result<EpisodePage> Client::ListEpisodes(const EpisodeFilter& f, CallOptions call) {
  wire::ListEpisodesService::Request req;
  req.environment_id(f.environment_id);
  req.robot_id(f.robot_id);
  req.split(f.split ? std::string(ToString(*f.split)) : std::string());
  req.started_after_ns(f.started_after_ns);
  req.started_before_ns(f.started_before_ns);
  req.page_size(f.page_size);
  req.page_token(f.page_token);
  HIMM_ASSIGN_OR_RETURN(auto rep, impl_->Call(impl_->list, std::move(req), call));
  EpisodePage page;
  page.next_page_token = rep.next_page_token();
  for (const auto& w : rep.episodes()) {
    HIMM_ASSIGN_OR_RETURN(Episode e, wire::FromWire(w));
    page.episodes.push_back(std::move(e));
  }
  return page;
}

Result<StoredObservation> Client::GetObservation(const std::string& episode_id, uint32_t step,
                                                 bool include_images, bool at_or_after,
                                                 CallOptions call) {
  wire::GetObservationService::Request req;
  req.episode_id(episode_id);
  req.step(step);
  req.include_images(include_images);
  req.at_or_after(at_or_after);
  HIMM_ASSIGN_OR_RETURN(auto rep, impl_->Call(impl_->get_obs, std::move(req), call));
  HIMM_ASSIGN_OR_RETURN(Observation o, wire::FromWire(rep.observation()));
  return StoredObservation{static_cast<int64_t>(rep.observation_id()), std::move(o)};
}

Result<uint32_t> Client::DeleteEpisode(const std::string& episode_id, CallOptions call) {
  wire::DeleteEpisodeService::Request req;
  req.episode_id(episode_id);
  HIMM_ASSIGN_OR_RETURN(auto rep, impl_->Call(impl_->del, std::move(req), call));
  return rep.observations_deleted();
}

Result<ServerInfo> Client::ServerStatus(bool check_integrity, CallOptions call) {
  wire::ServerStatusService::Request req;
  req.check_integrity(check_integrity);
  HIMM_ASSIGN_OR_RETURN(auto rep, impl_->Call(impl_->status, std::move(req), call));
  ServerInfo info;
  info.version = rep.version();
  info.uptime_s = rep.uptime_s();
  info.episodes = rep.episodes();
  info.open_episodes = rep.open_episodes();
  info.observations = rep.observations();
  info.database_bytes = rep.database_bytes();
  info.schema_version = rep.schema_version();
  for (const auto& q : rep.queues()) info.queues.push_back({q.name(), q.depth(), q.capacity()});
  info.integrity = rep.integrity();
  return info;
}

Result<MapView> Client::GetMap(const std::string& episode_id, const MapRequest& request,
                               CallOptions call) {
  wire::GetMapService::Request req;
  req.episode_id(episode_id);
  req.include_grid(request.include_grid);
  req.include_png(request.include_png);
  req.pixels_per_cell(static_cast<uint32_t>(std::max(0, request.pixels_per_cell)));
  req.draw_frontiers(request.draw_frontiers);
  wire::ToWireAll(request.highlight, &req.highlight());
  HIMM_ASSIGN_OR_RETURN(auto rep, impl_->Call(impl_->map, std::move(req), call));
  MapView v;
  v.cell_size = rep.cell_size();
  v.origin = {rep.origin_x(), rep.origin_y()};
  v.width = rep.width();
  v.height = rep.height();
  v.cells = std::move(rep.cells());
  v.explored = std::move(rep.explored());
  for (const auto& f : rep.frontiers()) v.frontiers.push_back(wire::FromWire(f));
  v.observations = rep.observations();
  v.png = std::move(rep.png());
  return v;
}

Result<Decomposition> Client::Decompose(const std::string& text, CallOptions call) {
  wire::DecomposeService::Request req;
  req.text(text);
  HIMM_ASSIGN_OR_RETURN(auto rep, impl_->Call(impl_->decompose, std::move(req), call));
  return wire::FromWire(rep.decomposition());
}

Result<GoalQueryResult> Client::QueryRegions(const GoalQuery& query, CallOptions call) {
  wire::QueryRegionsService::Request req;
  req.text(query.text);
  wire::ToWireOptional(query.decomposition, &req.decomposition());
  req.environment_id(query.environment_id);
  req.episode_ids(query.episode_ids);
  req.excluded_episode_id(query.excluded_episode_id);
  req.k(query.k);
  req.space(query.space);
  HIMM_ASSIGN_OR_RETURN(auto rep, impl_->Call(impl_->query_regions, std::move(req), call));
  GoalQueryResult out;
  out.decomposition = wire::FromWire(rep.decomposition());
  out.space = rep.space();
  for (const auto& w : rep.evidence()) {
    HIMM_ASSIGN_OR_RETURN(Evidence e, wire::FromWire(w));
    out.evidence.push_back(std::move(e));
  }
  return out;
}

Result<RecallResult> Client::Recall(const RecallQuery& query, CallOptions call) {
  wire::RecallService::Request req;
  req.environment_id(query.environment_id);
  req.episode_id(query.episode_id);
  wire::ToWire(query.rgb, &req.rgb());
  wire::ToWire(query.global_embedding, &req.global_embedding());
  wire::ToWireOptional(query.pose, &req.pose());
  req.instruction(query.instruction);
  wire::ToWireOptional(query.decomposition, &req.decomposition());
  req.k(query.k);
  req.evidence_k(query.evidence_k);
  req.render_map(query.render_map);
  if (query.replay_step) req.replay_step({*query.replay_step});
  HIMM_ASSIGN_OR_RETURN(auto rep, impl_->Call(impl_->recall, std::move(req), call));
  RecallResult out;
  out.decomposition = wire::FromWire(rep.decomposition());
  for (const auto& c : rep.candidates()) out.candidates.push_back(wire::FromWire(c));
  out.selected_episode_id = rep.selected_episode_id();
  for (const auto& w : rep.evidence()) {
    HIMM_ASSIGN_OR_RETURN(Evidence e, wire::FromWire(w));
    out.evidence.push_back(std::move(e));
  }
  out.explore = rep.explore();
  out.explore_reason = rep.explore_reason();
  out.target = wire::FromWire(rep.target());
  out.map_png = std::move(rep.map_png());
  return out;
}

Result<PruneResult> Client::PruneFrontiers(const PruneQuery& query, CallOptions call) {
  wire::PruneFrontiersService::Request req;
  req.episode_id(query.episode_id);
  wire::ToWireAll(query.frontiers, &req.frontiers());
  req.instruction(query.instruction);
  req.explore(query.explore);
  req.recalled_episode_id(query.recalled_episode_id);
  wire::ToWireAll(query.recalled_poses, &req.recalled_poses());
  wire::ToWire(query.target, &req.target());
  req.render(query.render);
  HIMM_ASSIGN_OR_RETURN(auto rep, impl_->Call(impl_->prune, std::move(req), call));
  PruneResult out;
  for (const auto& f : rep.kept()) out.kept.push_back(wire::FromWire(f));
  for (const auto& f : rep.pruned()) out.pruned.push_back(wire::FromWire(f));
  out.reason = rep.reason();
  out.goal = wire::FromWire(rep.goal());
  out.current_png = std::move(rep.current_png());
  out.recalled_png = std::move(rep.recalled_png());
  return out;
}

namespace {

Result<std::vector<Rule>> RulesFromWire(const std::vector<himm_msgs::msg::Rule>& in) {
  std::vector<Rule> out;
  for (const auto& w : in) {
    HIMM_ASSIGN_OR_RETURN(Rule r, wire::FromWire(w));
    out.push_back(std::move(r));
  }
  return out;
}

}  // namespace

Result<ExtractionResult> Client::ExtractRules(const std::string& episode_id, CallOptions call) {
  wire::ExtractRulesService::Request req;
  req.episode_id(episode_id);
  HIMM_ASSIGN_OR_RETURN(auto rep, impl_->Call(impl_->extract_rules, std::move(req), call));
  ExtractionResult out;
  out.record = wire::FromWire(rep.record());
  out.already_extracted = rep.already_extracted();
  HIMM_ASSIGN_OR_RETURN(out.added, RulesFromWire(rep.added()));
  HIMM_ASSIGN_OR_RETURN(out.merged, RulesFromWire(rep.merged()));
  return out;
}

Result<RuleQueryResult> Client::QueryRules(const RuleQuery& query, CallOptions call) {
  wire::QueryRulesService::Request req;
  req.question(query.question);
  wire::ToWire(query.question_embedding, &req.question_embedding());
  req.k(query.k);
  req.category(query.category);
  HIMM_ASSIGN_OR_RETURN(auto rep, impl_->Call(impl_->query_rules, std::move(req), call));
  HIMM_ASSIGN_OR_RETURN(auto rules, RulesFromWire(rep.rules()));
  RuleQueryResult out;
  for (size_t i = 0; i < rules.size(); ++i) {
    out.rules.push_back(
        {std::move(rules[i]), i < rep.similarities().size() ? rep.similarities()[i] : 0.0f});
  }
  out.prompt = rep.prompt();
  return out;
}

Result<std::vector<Rule>> Client::ListRules(const std::string& category, const std::string& key,
                                            CallOptions call) {
  wire::ListRulesService::Request req;
  req.category(category);
  req.key(key);
  HIMM_ASSIGN_OR_RETURN(auto rep, impl_->Call(impl_->list_rules, std::move(req), call));
  return RulesFromWire(rep.rules());
}

Result<bool> Client::DeleteRule(const std::string& rule_id, CallOptions call) {
  wire::DeleteRuleService::Request req;
  req.rule_id(rule_id);
  HIMM_ASSIGN_OR_RETURN(auto rep, impl_->Call(impl_->delete_rule, std::move(req), call));
  return rep.deleted();
}

Result<uint32_t> Client::ImportRules(const std::vector<Rule>& rules, CallOptions call) {
  wire::ImportRulesService::Request req;
  wire::ToWireAll(rules, &req.rules());
  HIMM_ASSIGN_OR_RETURN(auto rep, impl_->Call(impl_->import_rules, std::move(req), call));
  return rep.added();
}

}  // namespace himm::client
