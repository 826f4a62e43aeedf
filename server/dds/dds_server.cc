#include "himm/server/dds_server.h"

#include <spdlog/spdlog.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <functional>
#include <memory>
#include <thread>
#include <tuple>
#include <type_traits>
#include <utility>

#include "action_endpoint.h"
#include "edge.h"
#include "himm/common/clock.h"
#include "himm/common/mutex.h"
#include "himm/server/access_policy.h"
#include "himm/wire/actions.h"
#include "himm/wire/convert.h"
#include "himm/wire/dds.h"
#include "himm/wire/services.h"
#include "himm_msgs/msg/EventsPubSubTypes.h"
#include "ros2/diagnostic_msgsPubSubTypes.h"
#include "ros_views.h"

namespace himm::server {

namespace dds = eprosima::fastdds::dds;
namespace rtps = eprosima::fastrtps::rtps;
using ReturnCode_t = eprosima::fastrtps::types::ReturnCode_t;
using edge::Edge;
using edge::Endpoint;
using edge::ParticipantWatch;
using edge::PublishedTopic;
using edge::Requester;
using edge::ServiceChannel;
using edge::ViewTopics;

namespace {

// The longest deadline a request may ask for; beyond it the field is garbage, not a wish.
constexpr uint32_t kMaxDeadlineMs = 24u * 3600u * 1000u;

// The request header's fields, checked before anything runs: the reply goes back to
// client_id, so it must name one client the way an id does; request_id 0 is no id at all
// (retries are recognised by it); a deadline is at most a day.
Status CheckHeader(const himm_msgs::msg::RequestHeader& header, const ValidationLimits& limits) {
  Status id = ValidateClientId(header.client_id(), "header.client_id", limits);
  if (!id.ok()) {
    return header.client_id().empty()
               ? Status::InvalidArgument(
                     "header.client_id is empty: set it to an id unique to this client process "
                     "(letters, digits and . _ : / -); replies are addressed to it")
               : id;
  }
  if (header.request_id() == 0) {
    return Status::InvalidArgument(
        "header.request_id is 0: number the requests of a client from 1 and resend the same id "
        "on a retry");
  }
  if (header.deadline_ms() > kMaxDeadlineMs) {
    return Status::InvalidArgument("header.deadline_ms is " + std::to_string(header.deadline_ms()) +
                                   ", over a day (" + std::to_string(kMaxDeadlineMs) +
                                   "); 0 means no deadline");
  }
  return Status::Ok();
}

// Serves one service: checks each request's header, runs the handler on the pool with the
// request decoded by the service's codec and replies with the encoded result.
// The episode an owner-role request writes, held against the caller (AccessPolicy).
Status MayWriteOwn(const AccessPolicy& access, const Caller& caller, std::string_view,
                   const Episode& e) {
  return access.MayBegin(caller, e);
}
Status MayWriteOwn(const AccessPolicy& access, const Caller& caller, std::string_view service,
                   const EndEpisodeQuery& q) {
  return access.MayWrite(caller, service, q.episode_id);
}
Status MayWriteOwn(const AccessPolicy& access, const Caller& caller, std::string_view service,
                   const Observation& o) {
  return access.MayWrite(caller, service, o.episode_id);
}

// Whether `caller` may call `Svc` with `query`, from the service's row (wire::Role).
template <typename Svc, typename Query>
Status Permit(const AccessPolicy& access, const Caller& caller, const Query& query) {
  if constexpr (Svc::kRole == wire::Role::kAdmin) {
    return AccessPolicy::MayAdminister(caller, Svc::kName);
  } else if constexpr (Svc::kRole == wire::Role::kOwner) {
    return MayWriteOwn(access, caller, Svc::kName, query);
  } else {
    return Status::Ok();
  }
}

template <typename Svc>
class ServiceEndpoint final : public Endpoint {
 public:
  using Request = typename Svc::Request;
  using Response = typename Svc::Response;
  using Handler =
      std::function<Result<typename Svc::Reply>(const typename Svc::Query&, const CallContext&)>;
  // Says which requests are answered on the DDS thread that received them, with no hand-over
  // to a worker: only those whose handler takes microseconds and never waits.
  using RunsInline = bool (*)(const Request&);

  ServiceEndpoint(const Edge& edge, const wire::CdrLimits& limits,
                  const ValidationLimits& header_limits, Handler handler,
                  RunsInline runs_inline = nullptr)
      : edge_(edge),
        header_limits_(header_limits),
        handler_(std::move(handler)),
        runs_inline_(runs_inline),
        channel_(std::string(Svc::kName), edge, limits,
                 [this](auto sample, const Status& decoded, Requester from) {
                   OnRequest(std::move(sample), decoded, from);
                 }) {}

  Status Create() { return channel_.Create(); }
  void Close() override { channel_.Close(); }

 private:
  using Channel =
      ServiceChannel<Request, typename Svc::RequestType, Response, typename Svc::ResponseType>;

  void OnRequest(std::shared_ptr<typename Channel::Sample> sample, const Status& decoded,
                 const Requester& from) {
    const Request& request = sample->msg;
    if (!decoded.ok()) {
      Refuse(request, from, decoded.WithContext("request could not be decoded"));
      return;
    }
    if (Status header = CheckHeader(request.header(), header_limits_); !header.ok()) {
      Refuse(request, from, header);
      return;
    }
    const int64_t received_ns = edge_.clock->MonotonicNs();
    if (!edge_.accepting->load()) {
      Refuse(request, from, Status::Unavailable("himmd is shutting down; retry on restart"));
      return;
    }
    if (runs_inline_ != nullptr && runs_inline_(request)) {
      Execute(request, from, received_ns);
      return;
    }
    if (!edge_.pool->TrySubmit(
            [this, sample, from, received_ns] { Execute(sample->msg, from, received_ns); })) {
      Refuse(request, from,
             Status::Unavailable("himmd is busy (" + std::to_string(edge_.pool->capacity()) +
                                 " requests queued); retry with backoff"));
    }
  }

  // Answers a request that will not run, and says so in the log.
  void Refuse(const Request& request, const Requester& from, const Status& status) {
    spdlog::info("event=request_refused service={} client={} request={} code={} message=\"{}\"",
                 Svc::kName, request.header().client_id(), request.header().request_id(),
                 CodeName(status.code()), status.message());
    Reply(request, from, status, Response());
  }

  void Execute(const Request& request, const Requester& from, int64_t received_ns) {
    const Clock& clock = *edge_.clock;
    Response response;
    Status status;
    const uint32_t deadline_ms = request.header().deadline_ms();
    const double waited_ms = static_cast<double>(clock.MonotonicNs() - received_ns) * 1e-6;
    if (deadline_ms != 0 && waited_ms > deadline_ms) {
      status = Status::DeadlineExceeded(
          "request waited " + std::to_string(static_cast<int>(waited_ms)) +
          " ms in the queue, past its deadline of " + std::to_string(deadline_ms) + " ms");
    } else {
      try {
        status = Run(request, from.caller, response);
      } catch (const std::exception& e) {
        status = Status::Internal(std::string("unexpected error: ") + e.what());
      }
    }
    const double ms = static_cast<double>(clock.MonotonicNs() - received_ns) * 1e-6;
    if (status.ok()) {
      spdlog::debug("event=request service={} client={} request={} code=OK ms={:.2f}", Svc::kName,
                    request.header().client_id(), request.header().request_id(), ms);
    } else if (status.code() == Code::kPermissionDenied) {
      spdlog::warn("event=denied service={} identity=\"{}\" client={} request={} message=\"{}\"",
                   Svc::kName, from.caller.ToString(), request.header().client_id(),
                   request.header().request_id(), status.message());
    } else {
      spdlog::info("event=request service={} client={} request={} code={} ms={:.2f} message=\"{}\"",
                   Svc::kName, request.header().client_id(), request.header().request_id(),
                   CodeName(status.code()), ms, status.message());
    }
    Reply(request, from, status, std::move(response));
  }

  // Decodes, handles, encodes; the call's status.
  Status Run(const Request& request, const Caller& caller, Response& response) {
    Result<typename Svc::Query> query = Svc::Decode(request);
    if (!query.ok()) return query.status();
    const CallContext context{request.header().client_id(), request.header().request_id(), caller,
                              edge_.pool};
    Result<typename Svc::Reply> reply = handler_(*query, context);
    if (!reply.ok()) return reply.status();
    Svc::Encode(std::move(reply).value(), &response);
    return Status::Ok();
  }

  void Reply(const Request& request, const Requester& to, const Status& status, Response response) {
    auto reply = std::make_shared<Response>(std::move(response));
    reply->header().client_id(request.header().client_id());
    reply->header().request_id(request.header().request_id());
    wire::ToWire(status, &reply->status());
    channel_.Reply(to, std::move(reply));
  }

  const Edge& edge_;
  const ValidationLimits& header_limits_;
  Handler handler_;
  RunsInline runs_inline_;
  Channel channel_;  // last: its listener calls into the members above
};

// The change-event topic (docs/protocol.md, "Change events"): numbers, stamps with the run
// and writes each change MemoryService reports, in commit order.
class EventTopic {
 public:
  Status Create(dds::DomainParticipant* participant, dds::Publisher* publisher,
                const wire::DdsOptions& options, int64_t server_start_ns) {
    server_start_ns_ = server_start_ns;
    MutexLock lock(mu_);
    return topic_.Create(
        participant, publisher, dds::TypeSupport(new himm_msgs::msg::MemoryEventPubSubType()),
        wire::kEventTopic, wire::TopicWriterQos(options, wire::kEventHistoryDepth), "change-event");
  }

  void Publish(MemoryEvent e) {
    MutexLock lock(mu_);
    e.sequence = next_++;
    e.server_start_ns = server_start_ns_;
    himm_msgs::msg::MemoryEvent sample;
    wire::ToWire(e, &sample);
    if (!topic_.Write(&sample)) {
      spdlog::warn("event=change_event_failed sequence={} kind={}", e.sequence, ToString(e.kind));
    }
  }

  void Close() {
    MutexLock lock(mu_);
    topic_.Close();
  }

 private:
  Mutex mu_;
  uint64_t next_ HIMM_GUARDED_BY(mu_) = 1;
  int64_t server_start_ns_ = 0;
  PublishedTopic topic_ HIMM_GUARDED_BY(mu_);
};

// /diagnostics (docs/operations.md, "Diagnostics"): once a second, MemoryService::Diagnose
// with the edge's request queue, as one diagnostic_msgs/DiagnosticArray.
class DiagnosticsTopic {
 public:
  static constexpr int kPeriodMs = 1000;

  Status Create(dds::DomainParticipant* participant, dds::Publisher* publisher,
                const wire::DdsOptions& options, MemoryService& service, WorkerPool& pool,
                const Clock& clock) {
    // The last array stays for readers that join late; VOLATILE readers (rqt, the
    // aggregator) match too.
    HIMM_RETURN_IF_ERROR(topic_.Create(
        participant, publisher,
        dds::TypeSupport(new diagnostic_msgs::msg::DiagnosticArrayPubSubType()), "rt/diagnostics",
        wire::TopicWriterQos(options, 1), "diagnostics"));  // ROS 2 /diagnostics
    char host[256] = {};
    gethostname(host, sizeof host - 1);
    hardware_id_ = host;
    thread_ = std::thread([this, &service, &pool, &clock] { Loop(service, pool, clock); });
    return Status::Ok();
  }

  void Close() {
    {
      MutexLock lock(mu_);
      stopping_ = true;
    }
    cv_.NotifyAll();
    if (thread_.joinable()) thread_.join();
    topic_.Close();
  }

 private:
  void Loop(MemoryService& service, const WorkerPool& pool, const Clock& clock) {
    MutexLock lock(mu_);
    while (!stopping_) {
      lock.Unlock();
      Publish(service.Diagnose({RequestQueue(pool)}), clock.NowNs());
      lock.Lock();
      cv_.WaitFor(lock, std::chrono::milliseconds(kPeriodMs),
                  [&]() HIMM_REQUIRES(mu_) { return stopping_; });
    }
  }

  void Publish(const std::vector<ComponentHealth>& parts, int64_t now_ns) {
    diagnostic_msgs::msg::DiagnosticArray array;
    array.header().stamp().sec(static_cast<int32_t>(now_ns / 1'000'000'000));
    array.header().stamp().nanosec(static_cast<uint32_t>(now_ns % 1'000'000'000));
    for (const ComponentHealth& part : parts) {
      diagnostic_msgs::msg::DiagnosticStatus& s = array.status().emplace_back();
      s.level(static_cast<uint8_t>(part.level));
      s.name("himmd: " + part.name);
      s.message(part.message);
      s.hardware_id(hardware_id_);
      for (const auto& [key, value] : part.values) {
        diagnostic_msgs::msg::KeyValue& kv = s.values().emplace_back();
        kv.key(key);
        kv.value(value);
      }
    }
    if (!topic_.Write(&array)) spdlog::warn("event=diagnostics_failed");
  }

  PublishedTopic topic_;  // written by the thread only, closed after it stopped
  std::string hardware_id_;
  Mutex mu_;
  CondVar cv_;
  bool stopping_ HIMM_GUARDED_BY(mu_) = false;
  std::thread thread_;
};

}  // namespace

// Which requests of `Svc` are answered on the DDS thread that received them
// (ServiceEndpoint::RunsInline); none but the ones below.
template <typename Svc>
constexpr typename ServiceEndpoint<Svc>::RunsInline RunsInline() {
  return nullptr;
}
// A status without the integrity check is a few cached counters and SQLite aggregates
// (microseconds): answered where it arrives, it skips a thread hand-over that costs more
// than the call (docs/benchmarks.md), and it still answers while every worker is busy.
template <>
constexpr ServiceEndpoint<wire::ServerStatusService>::RunsInline
RunsInline<wire::ServerStatusService>() {
  return [](const wire::ServerStatusService::Request& r) { return !r.check_integrity(); };
}

struct DdsServer::Impl {
  dds::DomainParticipant* participant = nullptr;
  std::atomic<bool> accepting{true};
  std::unique_ptr<ParticipantWatch> watch;
  Edge edge;  // set up by Start before anything is served
  std::vector<std::unique_ptr<Endpoint>> endpoints;
  EventTopic events;
  DiagnosticsTopic diagnostics;
  ViewTopics views;
  Status first_error;  // of the Serve calls

  wire::CdrLimits small_requests;
  wire::CdrLimits bulk_requests;
  ValidationLimits limits;          // of the request headers
  dds::DataWriterQos feedback_qos;  // of the actions' feedback and status topics
  dds::DataWriterQos status_qos;
  MemoryService* service = nullptr;

  // Serves the row `Svc` with its MemoryService::Handle, behind the row's access check.
  template <typename Svc>
  void Serve() {
    using Query = typename Svc::Query;
    typename ServiceEndpoint<Svc>::Handler h = [s = service](const Query& q, const CallContext& c) {
      return s->Handle(typename Svc::Tag{}, q, c);
    };
    if constexpr (Svc::kRole != wire::Role::kFleet) {
      h = [&access = service->access(), inner = std::move(h)](
              const Query& q, const CallContext& c) -> Result<typename Svc::Reply> {
        HIMM_RETURN_IF_ERROR(Permit<Svc>(access, c.caller, q));
        return inner(q, c);
      };
    }
    if (!first_error.ok()) return;
    auto ep = std::make_unique<ServiceEndpoint<Svc>>(
        edge, Svc::kBulkRequest ? bulk_requests : small_requests, limits, std::move(h),
        RunsInline<Svc>());
    first_error = ep->Create();
    endpoints.push_back(std::move(ep));
  }

  // Serves the action `Act` with `handler` (edge::ActionEndpoint::Handler).
  template <typename Act>
  void ServeAction(typename edge::ActionEndpoint<Act>::Handler handler) {
    if (!first_error.ok()) return;
    if constexpr (Act::kRole != wire::Role::kFleet) {
      handler = [&access = service->access(), inner = std::move(handler)](
                    const typename Act::Goal& goal, const Caller& caller, const auto& progress,
                    const auto& canceled) -> Result<typename Act::Final> {
        HIMM_RETURN_IF_ERROR(Permit<Act>(access, caller, goal));
        return inner(goal, caller, progress, canceled);
      };
    }
    auto ep = std::make_unique<edge::ActionEndpoint<Act>>(
        edge, Act::kBulkGoal ? bulk_requests : small_requests, small_requests, feedback_qos,
        status_qos, std::move(handler));
    first_error = ep->Create();
    endpoints.push_back(std::move(ep));
  }

  // The service table: every service of wire::AllServices and every action of
  // wire::AllActions, one line each.
  Status ServeAll();
};

Status DdsServer::Impl::ServeAll() {
  using namespace himm::wire;  // NOLINT: the service declarations
  MemoryService& m = *service;
  std::apply([this](auto... svc) { (Serve<decltype(svc)>(), ...); }, AllServices{});
  ServeAction<DistillRulesAction>(
      [&m](const DistillGoal& goal, const Caller&, const auto& progress, const auto& canceled) {
        return m.DistillRules(goal, progress, canceled);
      });
  ServeAction<ImportRuleSetAction>(
      [&m](const Rules& rules, const Caller&, const auto& progress, const auto& canceled) {
        return m.ImportRuleSet(rules, progress, canceled);
      });
  constexpr size_t kServed = std::tuple_size_v<AllServices> + std::tuple_size_v<AllActions>;
  if (first_error.ok() && endpoints.size() != kServed) {
    return Status::Internal("the service table serves " + std::to_string(endpoints.size()) +
                            " of " + std::to_string(kServed) + " services and actions");
  }
  return first_error;
}

DdsServer::DdsServer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
DdsServer::~DdsServer() { Close(); }

void DdsServer::StopAccepting() { impl_->accepting = false; }

void DdsServer::Close() {
  if (impl_->participant == nullptr) return;
  for (auto& ep : impl_->endpoints) ep->Close();
  impl_->endpoints.clear();
  impl_->service->SetEventSink(nullptr);  // the pool has drained: no change is in flight
  impl_->events.Close();
  impl_->diagnostics.Close();
  impl_->views.Close();
  wire::DeleteParticipant(impl_->participant);
  impl_->participant = nullptr;
}

namespace {

wire::ServerAnnouncement ThisServer(const wire::DdsOptions& options, const std::string& database,
                                    const Clock& clock) {
  wire::ServerAnnouncement a;
  char host[256] = {};
  a.host = gethostname(host, sizeof host - 1) == 0 ? host : "?";
  a.pid = getpid();
  std::error_code ec;
  const std::filesystem::path absolute = std::filesystem::absolute(database, ec);
  a.database = ec ? database : absolute.string();
  a.partition = options.partition;
  a.started_ns = clock.NowNs();
  return a;
}

// Waits `options.server_discovery_ms` for another himmd on this domain and partition: one
// that started before this one (or at the same time on a lower host and pid) is an error.
Status CheckAlone(const wire::DdsOptions& options, const ParticipantWatch& watch,
                  const wire::ServerAnnouncement& self, const Clock& clock) {
  if (options.allow_other_servers) return Status::Ok();
  const int64_t until = clock.MonotonicNs() + int64_t{options.server_discovery_ms} * 1'000'000;
  // One of this host and database is this server before a restart (this one holds the
  // database's lock), still announced by a discovery server until its lease runs out.
  auto earlier = [&](const wire::ServerAnnouncement& o) {
    if (o.host == self.host && o.database == self.database) return false;
    return std::tie(o.started_ns, o.host, o.pid) < std::tie(self.started_ns, self.host, self.pid);
  };
  for (;;) {
    for (const wire::ServerAnnouncement& other : watch.servers().InPartition(options.partition)) {
      if (!earlier(other)) continue;
      return Status::FailedPrecondition(
          "another himmd answers on DDS domain " + std::to_string(options.domain) +
          (options.partition.empty() ? "" : " partition '" + options.partition + "'") + ": " +
          other.Describe() +
          "; two would split the fleet's memory. Stop it, or serve another domain or "
          "partition (dds.domain, dds.partition), or set dds.allow_other_servers");
    }
    if (clock.MonotonicNs() >= until) return Status::Ok();
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

}  // namespace

Result<std::unique_ptr<DdsServer>> DdsServer::Start(const wire::DdsOptions& options,
                                                    const ValidationLimits& limits,
                                                    MemoryService& service, WorkerPool& pool,
                                                    const std::string& database, const Clock& clock,
                                                    const wire::ViewOptions& views) {
  auto impl = std::make_unique<Impl>();
  impl->small_requests.max_bytes = limits.max_request_bytes;
  impl->bulk_requests.max_bytes = limits.max_bulk_request_bytes;
  impl->limits = limits;
  impl->service = &service;
  Edge& edge = impl->edge;
  edge.pool = &pool;
  edge.clock = &clock;
  edge.accepting = &impl->accepting;
  edge.reply_wait_ms = options.reply_wait_ms;
  edge.reply_qos = wire::rosrpc::GatedReplyQos(options);
  // ROS 2's defaults: feedback like any topic (RELIABLE, VOLATILE, 10 deep), status
  // TRANSIENT_LOCAL and 1 deep (rcl_action_qos_profile_status_default).
  impl->feedback_qos = wire::ReplyWriterQos(options, 10);
  impl->status_qos = wire::TopicWriterQos(options, 1);
  impl->watch = std::make_unique<ParticipantWatch>(options.partition);
  impl->watch->set_reader_hook(
      [&views = impl->views](const std::string& topic) { views.ReaderDiscovered(topic); });
  edge.watch = impl->watch.get();
  edge.rmw_cyclone = &impl->watch->rmw_cyclone();
  edge.defer = [&pool](std::function<void()> job) { return pool.TrySubmit(std::move(job)); };
  const wire::ServerAnnouncement self = ThisServer(options, database, clock);
  HIMM_ASSIGN_OR_RETURN(impl->participant,
                        wire::CreateParticipant(options, "himmd", impl->watch.get(), &self));
  edge.participant = impl->participant;
  std::unique_ptr<DdsServer> server(new DdsServer(std::move(impl)));
  Impl& s = *server->impl_;
  HIMM_RETURN_IF_ERROR(CheckAlone(options, *s.watch, self, clock));
  const bool secure = wire::UsesSecurity(s.participant);
  s.watch->set_secure(secure);
  dds::PublisherQos pub_qos = dds::PUBLISHER_QOS_DEFAULT;
  dds::SubscriberQos sub_qos = dds::SUBSCRIBER_QOS_DEFAULT;
  wire::DdsOptions served = options;
  served.security.enable = secure;
  wire::SetPartitions(wire::ServerPartitions(served), pub_qos, sub_qos);
  s.edge.publisher = s.participant->create_publisher(pub_qos);
  s.edge.subscriber = s.participant->create_subscriber(sub_qos);
  if (s.edge.publisher == nullptr || s.edge.subscriber == nullptr) {
    return Status::Internal("cannot create the DDS publisher and subscriber");
  }
  // Events first: a change made by the first request served is published.
  HIMM_RETURN_IF_ERROR(s.events.Create(s.participant, s.edge.publisher, options, clock.NowNs()));
  service.SetEventSink([&events = s.events](MemoryEvent e) { events.Publish(std::move(e)); });
  HIMM_RETURN_IF_ERROR(s.ServeAll());
  HIMM_RETURN_IF_ERROR(
      s.diagnostics.Create(s.participant, s.edge.publisher, options, service, pool, clock));
  HIMM_RETURN_IF_ERROR(
      s.views.Create(s.participant, s.edge.publisher, options, views, service, clock));
  s.watch->set_serving();
  return server;
}

}  // namespace himm::server
