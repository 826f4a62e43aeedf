#include "himm/server/dds_server.h"

#include <spdlog/spdlog.h>

#include <fastdds/rtps/common/WriteParams.h>
#include <atomic>
#include <fastdds/dds/core/status/SubscriptionMatchedStatus.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <functional>

#include "himm/common/clock.h"
#include "himm/wire/checked_type.h"
#include "himm/wire/convert.h"
#include "himm/wire/services.h"

namespace himm::server {

namespace dds = eprosima::fastdds::dds;
namespace rtps = eprosima::fastrtps::rtps;
using ReturnCode_t = eprosima::fastrtps::types::ReturnCode_t;

namespace {

// Counts samples dropped undecodable (their header broken too, so nobody can be answered)
// and logs them at most once a second, so that a flood of garbage cannot flood the log.
class DropLog {
 public:
  explicit DropLog(std::string_view service) : service_(service) {}

  void Dropped(const Status& why) {
    const uint64_t total = ++dropped_;
    const int64_t now = SystemClock().MonotonicNs();
    int64_t last = last_log_ns_.load();
    if (now - last < 1'000'000'000 && total > 1) return;
    if (!last_log_ns_.compare_exchange_strong(last, now)) return;
    spdlog::warn("event=request_dropped service={} dropped_total={} reason=\"{}\"", service_, total,
                 why.ToString());
  }

 private:
  std::string_view service_;
  std::atomic<uint64_t> dropped_{0};
  std::atomic<int64_t> last_log_ns_{0};
};

// Type-erased endpoint so the server can hold all of them in one list.
class Endpoint {
 public:
  virtual ~Endpoint() = default;
  virtual void Close() = 0;
};

// Serves one service: takes requests, runs `handler` on the pool, writes the replies.
template <typename Svc>
class ServiceEndpoint final : public Endpoint, public dds::DataReaderListener {
 public:
  using Request = typename Svc::Request;
  using Response = typename Svc::Response;
  // Fills the response (except header and status) and returns the call's status.
  using Handler = std::function<Status(const Request&, Response&)>;

  ServiceEndpoint(dds::DomainParticipant* participant, dds::Publisher* publisher,
                  dds::Subscriber* subscriber, WorkerPool& pool, std::atomic<bool>& accepting,
                  const wire::CdrLimits& limits, Handler handler)
      : limits_(limits),
        participant_(participant),
        publisher_(publisher),
        subscriber_(subscriber),
        pool_(pool),
        accepting_(accepting),
        handler_(std::move(handler)) {}

  Status Create() {
    dds::TypeSupport req_type(new wire::CheckedType<Request, typename Svc::RequestType>(
        limits_, [this](const Status& s) { drops_.Dropped(s); }));
    dds::TypeSupport rep_type(new typename Svc::ResponseType());
    if (req_type.register_type(participant_) != ReturnCode_t::RETCODE_OK ||
        rep_type.register_type(participant_) != ReturnCode_t::RETCODE_OK) {
      return Status::Internal("cannot register the types of " + std::string(Svc::kName));
    }
    req_topic_ = participant_->create_topic(wire::RequestTopic(Svc::kName),
                                            req_type.get_type_name(), dds::TOPIC_QOS_DEFAULT);
    rep_topic_ = participant_->create_topic(wire::ReplyTopic(Svc::kName), rep_type.get_type_name(),
                                            dds::TOPIC_QOS_DEFAULT);
    if (req_topic_ == nullptr || rep_topic_ == nullptr) {
      return Status::Internal("cannot create the topics of " + std::string(Svc::kName));
    }
    writer_ = publisher_->create_datawriter(rep_topic_, wire::ServiceWriterQos());
    reader_ = subscriber_->create_datareader(req_topic_, wire::ServiceReaderQos(), this);
    if (writer_ == nullptr || reader_ == nullptr) {
      return Status::Internal("cannot create the endpoints of " + std::string(Svc::kName));
    }
    return Status::Ok();
  }

  void Close() override {
    if (reader_ != nullptr) {
      reader_->set_listener(nullptr);
      subscriber_->delete_datareader(reader_);
      reader_ = nullptr;
    }
    if (writer_ != nullptr) {
      publisher_->delete_datawriter(writer_);
      writer_ = nullptr;
    }
  }

  void on_data_available(dds::DataReader* reader) override {
    while (true) {
      auto request = std::make_shared<Request>();
      dds::SampleInfo info;
      if (reader->take_next_sample(request.get(), &info) != ReturnCode_t::RETCODE_OK) break;
      if (!info.valid_data) continue;
      const Status decoded = wire::TakeDecodeError();
      // rmw_fastrtps correlation: the reply's related identity is the request's sample
      // identity, with the writer GUID replaced by the requester's reply-reader GUID when the
      // request carried one.
      rtps::SampleIdentity related = info.sample_identity;
      if (info.related_sample_identity.writer_guid() != rtps::GUID_t::unknown()) {
        related.writer_guid(info.related_sample_identity.writer_guid());
      }
      if (!decoded.ok()) {
        Refuse(*request, related, decoded.WithContext("request could not be decoded"));
        continue;
      }
      const int64_t received_ns = SystemClock().MonotonicNs();
      if (!accepting_.load()) {
        Refuse(*request, related, Status::Unavailable("himmd is shutting down; retry on restart"));
        continue;
      }
      const bool queued = pool_.TrySubmit(
          [this, request, related, received_ns] { Execute(*request, related, received_ns); });
      if (!queued) {
        Refuse(*request, related,
               Status::Unavailable("himmd is busy (" + std::to_string(pool_.capacity()) +
                                   " requests queued); retry with backoff"));
      }
    }
  }

 private:
  // Answers a request that will not run, and says so in the log.
  void Refuse(const Request& request, const rtps::SampleIdentity& related, const Status& status) {
    spdlog::info("event=request_refused service={} client={} request={} code={} message=\"{}\"",
                 Svc::kName, request.header().client_id(), request.header().request_id(),
                 CodeName(status.code()), status.message());
    Reply(request, related, status, Response());
  }

  void Execute(const Request& request, const rtps::SampleIdentity& related, int64_t received_ns) {
    Response response;
    Status status;
    const uint32_t deadline_ms = request.header().deadline_ms();
    const double waited_ms = static_cast<double>(SystemClock().MonotonicNs() - received_ns) * 1e-6;
    if (deadline_ms != 0 && waited_ms > deadline_ms) {
      status = Status::DeadlineExceeded(
          "request waited " + std::to_string(static_cast<int>(waited_ms)) +
          " ms in the queue, past its deadline of " + std::to_string(deadline_ms) + " ms");
    } else {
      try {
        status = handler_(request, response);
      } catch (const std::exception& e) {
        status = Status::Internal(std::string("unexpected error: ") + e.what());
      }
    }
    const double ms = static_cast<double>(SystemClock().MonotonicNs() - received_ns) * 1e-6;
    if (status.ok()) {
      spdlog::debug("event=request service={} client={} request={} code=OK ms={:.2f}", Svc::kName,
                    request.header().client_id(), request.header().request_id(), ms);
    } else {
      spdlog::info("event=request service={} client={} request={} code={} ms={:.2f} message=\"{}\"",
                   Svc::kName, request.header().client_id(), request.header().request_id(),
                   CodeName(status.code()), ms, status.message());
    }
    Reply(request, related, status, std::move(response));
  }

  void Reply(const Request& request, const rtps::SampleIdentity& related, const Status& status,
             Response response) {
    response.header().client_id(request.header().client_id());
    response.header().request_id(request.header().request_id());
    wire::ToWire(status, &response.status());
    rtps::WriteParams params;
    params.related_sample_identity(related);
    std::lock_guard lock(write_mu_);
    if (writer_ == nullptr || !writer_->write(&response, params)) {
      spdlog::warn("event=reply_failed service={} client={} request={}", Svc::kName,
                   request.header().client_id(), request.header().request_id());
    }
  }

  wire::CdrLimits limits_;
  DropLog drops_{Svc::kName};
  dds::DomainParticipant* participant_;
  dds::Publisher* publisher_;
  dds::Subscriber* subscriber_;
  WorkerPool& pool_;
  std::atomic<bool>& accepting_;
  Handler handler_;
  dds::Topic* req_topic_ = nullptr;
  dds::Topic* rep_topic_ = nullptr;
  dds::DataWriter* writer_ = nullptr;
  dds::DataReader* reader_ = nullptr;
  std::mutex write_mu_;
};

Result<EpisodeFilter> FilterFromWire(const himm_msgs::srv::ListEpisodes_Request& r) {
  EpisodeFilter f;
  f.environment_id = r.environment_id();
  f.robot_id = r.robot_id();
  if (!r.split().empty()) {
    HIMM_ASSIGN_OR_RETURN(f.split, ParseSplit(r.split()));
  }
  f.started_after_ns = r.started_after_ns();
  f.started_before_ns = r.started_before_ns();
  f.page_size = r.page_size();
  f.page_token = r.page_token();
  return f;
}

}  // namespace

struct DdsServer::Impl {
  dds::DomainParticipant* participant = nullptr;
  dds::Publisher* publisher = nullptr;
  dds::Subscriber* subscriber = nullptr;
  std::atomic<bool> accepting{true};
  std::vector<std::unique_ptr<Endpoint>> endpoints;

  wire::CdrLimits small_requests;
  wire::CdrLimits bulk_requests;

  template <typename Svc>
  Status Add(WorkerPool& pool, typename ServiceEndpoint<Svc>::Handler handler) {
    auto ep = std::make_unique<ServiceEndpoint<Svc>>(
        participant, publisher, subscriber, pool, accepting,
        Svc::kBulkRequest ? bulk_requests : small_requests, std::move(handler));
    HIMM_RETURN_IF_ERROR(ep->Create());
    endpoints.push_back(std::move(ep));
    return Status::Ok();
  }
};

DdsServer::DdsServer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
DdsServer::~DdsServer() { Close(); }

void DdsServer::StopAccepting() { impl_->accepting = false; }

void DdsServer::Close() {
  if (impl_->participant == nullptr) return;
  for (auto& ep : impl_->endpoints) ep->Close();
  impl_->endpoints.clear();
  wire::DeleteParticipant(impl_->participant);
  impl_->participant = nullptr;
}

Result<std::unique_ptr<DdsServer>> DdsServer::Start(const wire::DdsOptions& options,
                                                    const ValidationLimits& limits,
                                                    MemoryService& service, WorkerPool& pool) {
  auto impl = std::make_unique<Impl>();
  impl->small_requests.max_bytes = limits.max_request_bytes;
  impl->bulk_requests.max_bytes = limits.max_bulk_request_bytes;
  HIMM_ASSIGN_OR_RETURN(impl->participant, wire::CreateParticipant(options, "himmd"));
  std::unique_ptr<DdsServer> server(new DdsServer(std::move(impl)));
  Impl& s = *server->impl_;
  dds::PublisherQos pub_qos = dds::PUBLISHER_QOS_DEFAULT;
  dds::SubscriberQos sub_qos = dds::SUBSCRIBER_QOS_DEFAULT;
  if (!options.partition.empty()) {
    pub_qos.partition().push_back(options.partition.c_str());
    sub_qos.partition().push_back(options.partition.c_str());
  }
  s.publisher = s.participant->create_publisher(pub_qos);
  s.subscriber = s.participant->create_subscriber(sub_qos);
  if (s.publisher == nullptr || s.subscriber == nullptr) {
    return Status::Internal("cannot create the DDS publisher and subscriber");
  }

  using namespace himm::wire;  // NOLINT: the service traits
  HIMM_RETURN_IF_ERROR(s.Add<BeginEpisodeService>(pool, [&service](const auto& req, auto& rep) {
    HIMM_ASSIGN_OR_RETURN(Episode e, FromWire(req.episode()));
    HIMM_ASSIGN_OR_RETURN(BeginResult r, service.BeginEpisode(e));
    rep.episode_id(r.episode_id);
    rep.duplicate(r.duplicate);
    return Status::Ok();
  }));
  HIMM_RETURN_IF_ERROR(s.Add<EndEpisodeService>(pool, [&service](const auto& req, auto& rep) {
    HIMM_ASSIGN_OR_RETURN(
        bool dup, service.EndEpisode(req.episode_id(), req.end_ns(), FromWire(req.outcome())));
    rep.duplicate(dup);
    return Status::Ok();
  }));
  HIMM_RETURN_IF_ERROR(s.Add<GetEpisodeService>(pool, [&service](const auto& req, auto& rep) {
    HIMM_ASSIGN_OR_RETURN(Episode e, service.GetEpisode(req.episode_id()));
    ToWire(e, &rep.episode());
    return Status::Ok();
  }));
  HIMM_RETURN_IF_ERROR(s.Add<ListEpisodesService>(pool, [&service](const auto& req, auto& rep) {
    HIMM_ASSIGN_OR_RETURN(EpisodeFilter f, FilterFromWire(req));
    HIMM_ASSIGN_OR_RETURN(EpisodePage page, service.ListEpisodes(f));
    ToWireAll(page.episodes, &rep.episodes());
    rep.next_page_token(page.next_page_token);
    return Status::Ok();
  }));
  HIMM_RETURN_IF_ERROR(s.Add<DeleteEpisodeService>(pool, [&service](const auto& req, auto& rep) {
    HIMM_ASSIGN_OR_RETURN(uint32_t n, service.DeleteEpisode(req.episode_id()));
    spdlog::info("event=episode_deleted episode={} observations={} client={}", req.episode_id(), n,
                 req.header().client_id());
    rep.observations_deleted(n);
    return Status::Ok();
  }));
  HIMM_RETURN_IF_ERROR(
      s.Add<IngestObservationService>(pool, [&service](const auto& req, auto& rep) {
        HIMM_ASSIGN_OR_RETURN(Observation o, FromWire(req.observation()));
        HIMM_ASSIGN_OR_RETURN(IngestResult r, service.IngestObservation(o));
        rep.observation_id(static_cast<uint64_t>(r.observation_id));
        rep.duplicate(r.duplicate);
        return Status::Ok();
      }));
  HIMM_RETURN_IF_ERROR(s.Add<GetObservationService>(pool, [&service](const auto& req, auto& rep) {
    HIMM_ASSIGN_OR_RETURN(StoredObservation o,
                          service.GetObservation(req.episode_id(), req.step(), req.include_images(),
                                                 req.at_or_after()));
    rep.observation_id(static_cast<uint64_t>(o.observation_id));
    ToWire(o.observation, &rep.observation());
    return Status::Ok();
  }));
  HIMM_RETURN_IF_ERROR(
      s.Add<ServerStatusService>(pool, [&service, &pool](const auto& req, auto& rep) {
        HIMM_ASSIGN_OR_RETURN(StatusReport r, service.ServerStatus(req.check_integrity()));
        rep.version(r.version);
        rep.uptime_s(r.uptime_s);
        rep.episodes(r.store.episodes);
        rep.open_episodes(r.store.open_episodes);
        rep.observations(r.store.observations);
        rep.database_bytes(r.store.database_bytes);
        rep.schema_version(r.store.schema_version);
        himm_msgs::msg::QueueDepth workers, writes;
        workers.name("requests");
        workers.depth(static_cast<uint32_t>(pool.depth()));
        workers.capacity(static_cast<uint32_t>(pool.capacity()));
        writes.name("store_writes");
        writes.depth(r.store.write_queue_depth);
        writes.capacity(r.store.write_queue_capacity);
        himm_msgs::msg::QueueDepth maps;
        maps.name("map_updates");
        maps.depth(r.map_updates_pending);
        maps.capacity(0);  // unbounded: one entry per episode at most
        himm_msgs::msg::QueueDepth index;
        index.name("index_pending");  // vectors waiting for their HNSW graph
        index.depth(static_cast<uint32_t>(r.index.pending));
        index.capacity(0);  // unbounded
        rep.queues({workers, writes, maps, index});
        rep.integrity(r.integrity);
        return Status::Ok();
      }));
  HIMM_RETURN_IF_ERROR(s.Add<GetMapService>(pool, [&service](const auto& req, auto& rep) {
    HIMM_ASSIGN_OR_RETURN(MapSnapshot snap, service.GetMap(req.episode_id()));
    const OccupancyMap& m = snap.map;
    rep.cell_size(m.options().cell_size);
    rep.origin_x(m.origin().x());
    rep.origin_y(m.origin().y());
    rep.width(static_cast<uint32_t>(m.width()));
    rep.height(static_cast<uint32_t>(m.height()));
    if (req.include_grid() && !m.cells().empty()) {
      rep.cells().assign(m.cells().datastart, m.cells().dataend);
      rep.explored().assign(m.explored().datastart, m.explored().dataend);
    }
    ToWireAll(m.frontiers(), &rep.frontiers());
    rep.observations(snap.observations);
    if (req.include_png()) {
      RenderOptions ro;
      ro.pixels_per_cell =
          req.pixels_per_cell() == 0 ? 4 : static_cast<int>(std::min(req.pixels_per_cell(), 32u));
      ro.frontiers = req.draw_frontiers();
      for (const auto& p : req.highlight()) ro.highlighted.push_back(FromWire(p));
      rep.png(m.RenderPng(ro));
    }
    return Status::Ok();
  }));
  HIMM_RETURN_IF_ERROR(s.Add<DecomposeService>(pool, [&service](const auto& req, auto& rep) {
    HIMM_ASSIGN_OR_RETURN(Decomposition d, service.Decompose(req.text()));
    ToWire(d, &rep.decomposition());
    return Status::Ok();
  }));
  HIMM_RETURN_IF_ERROR(s.Add<QueryRegionsService>(pool, [&service](const auto& req, auto& rep) {
    GoalQuery q;
    q.text = req.text();
    if (!req.decomposition().empty()) q.decomposition = FromWire(req.decomposition()[0]);
    q.environment_id = req.environment_id();
    q.episode_ids = req.episode_ids();
    q.excluded_episode_id = req.excluded_episode_id();
    q.k = req.k() == 0 ? 5 : req.k();
    q.space = req.space();
    HIMM_ASSIGN_OR_RETURN(GoalQueryResult r, service.QueryRegions(q));
    ToWire(r.decomposition, &rep.decomposition());
    rep.space(r.space);
    ToWireAll(r.evidence, &rep.evidence());
    return Status::Ok();
  }));
  HIMM_RETURN_IF_ERROR(s.Add<RecallService>(pool, [&service](const auto& req, auto& rep) {
    RecallQuery q;
    q.environment_id = req.environment_id();
    q.episode_id = req.episode_id();
    HIMM_ASSIGN_OR_RETURN(q.rgb, FromWire(req.rgb()));
    q.global_embedding = FromWire(req.global_embedding());
    if (!req.pose().empty()) q.pose = FromWire(req.pose()[0]);
    q.instruction = req.instruction();
    if (!req.decomposition().empty()) q.decomposition = FromWire(req.decomposition()[0]);
    q.k = req.k() == 0 ? 10 : req.k();
    q.evidence_k = req.evidence_k() == 0 ? 5 : req.evidence_k();
    q.render_map = req.render_map();
    if (!req.replay_step().empty()) q.replay_step = req.replay_step()[0];
    HIMM_ASSIGN_OR_RETURN(RecallResult r, service.Recall(q));
    ToWire(r.decomposition, &rep.decomposition());
    ToWireAll(r.candidates, &rep.candidates());
    rep.selected_episode_id(r.selected_episode_id);
    ToWireAll(r.evidence, &rep.evidence());
    rep.explore(r.explore);
    rep.explore_reason(r.explore_reason);
    ToWire(r.target, &rep.target());
    rep.map_png(std::move(r.map_png));
    return Status::Ok();
  }));
  HIMM_RETURN_IF_ERROR(s.Add<PruneFrontiersService>(pool, [&service](const auto& req, auto& rep) {
    PruneQuery q;
    q.episode_id = req.episode_id();
    for (const auto& f : req.frontiers()) q.frontiers.push_back(FromWire(f));
    q.instruction = req.instruction();
    q.explore = req.explore();
    q.recalled_episode_id = req.recalled_episode_id();
    for (const auto& p : req.recalled_poses()) q.recalled_poses.push_back(FromWire(p));
    q.target = FromWire(req.target());
    q.render = req.render();
    HIMM_ASSIGN_OR_RETURN(PruneResult r, service.PruneFrontiers(q));
    ToWireAll(r.kept, &rep.kept());
    ToWireAll(r.pruned, &rep.pruned());
    rep.reason(r.reason);
    ToWire(r.goal, &rep.goal());
    rep.current_png(std::move(r.current_png));
    rep.recalled_png(std::move(r.recalled_png));
    return Status::Ok();
  }));

  HIMM_RETURN_IF_ERROR(s.Add<ExtractRulesService>(pool, [&service](const auto& req, auto& rep) {
    HIMM_ASSIGN_OR_RETURN(ExtractionResult r, service.ExtractRules(req.episode_id()));
    ToWire(r.record, &rep.record());
    rep.already_extracted(r.already_extracted);
    ToWireAll(r.added, &rep.added());
    ToWireAll(r.merged, &rep.merged());
    return Status::Ok();
  }));
  HIMM_RETURN_IF_ERROR(s.Add<QueryRulesService>(pool, [&service](const auto& req, auto& rep) {
    RuleQuery q;
    q.question = req.question();
    q.question_embedding = FromWire(req.question_embedding());
    q.k = req.k() == 0 ? 5 : req.k();
    q.category = req.category();
    HIMM_ASSIGN_OR_RETURN(RuleQueryResult r, service.QueryRules(q));
    rep.rules().resize(r.rules.size());
    for (size_t i = 0; i < r.rules.size(); ++i) {
      ToWire(r.rules[i].rule, &rep.rules()[i]);
      rep.similarities().push_back(r.rules[i].similarity);
    }
    rep.prompt(r.prompt);
    return Status::Ok();
  }));
  HIMM_RETURN_IF_ERROR(s.Add<ListRulesService>(pool, [&service](const auto& req, auto& rep) {
    HIMM_ASSIGN_OR_RETURN(auto rules, service.ListRules(req.category(), req.key()));
    ToWireAll(rules, &rep.rules());
    return Status::Ok();
  }));
  HIMM_RETURN_IF_ERROR(s.Add<DeleteRuleService>(pool, [&service](const auto& req, auto& rep) {
    HIMM_ASSIGN_OR_RETURN(bool deleted, service.DeleteRule(req.rule_id()));
    if (deleted) {
      spdlog::info("event=rule_deleted rule={} client={}", req.rule_id(), req.header().client_id());
    }
    rep.deleted(deleted);
    return Status::Ok();
  }));
  HIMM_RETURN_IF_ERROR(s.Add<ImportRulesService>(pool, [&service](const auto& req, auto& rep) {
    std::vector<Rule> rules;
    for (const auto& w : req.rules()) {
      HIMM_ASSIGN_OR_RETURN(Rule r, FromWire(w));
      rules.push_back(std::move(r));
    }
    HIMM_ASSIGN_OR_RETURN(uint32_t added, service.ImportRules(rules));
    rep.added(added);
    rep.merged(static_cast<uint32_t>(rules.size()) - added);
    return Status::Ok();
  }));
  return server;
}

}  // namespace himm::server
