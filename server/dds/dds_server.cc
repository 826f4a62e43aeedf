#include "himm/server/dds_server.h"

#include <spdlog/spdlog.h>

#include <fastdds/rtps/common/InstanceHandle.h>
#include <fastdds/rtps/common/WriteParams.h>
#include <fastdds/rtps/writer/WriterDiscoveryInfo.h>
#include <unistd.h>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <fastdds/dds/core/status/SubscriptionMatchedStatus.hpp>
#include <fastdds/dds/domain/DomainParticipantListener.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/DataWriterListener.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <sstream>
#include <thread>
#include <tuple>
#include <type_traits>
#include <utility>

#include "himm/common/clock.h"
#include "himm/server/access_policy.h"
#include "himm/wire/checked_type.h"
#include "himm/wire/convert.h"
#include "himm/wire/dds.h"
#include "himm/wire/rmw_samples.h"
#include "himm/wire/services.h"
#include "himm_msgs/msg/EventsPubSubTypes.h"
#include "ros_diagnosticsPubSubTypes.h"

namespace himm::server {

namespace dds = eprosima::fastdds::dds;
namespace rtps = eprosima::fastrtps::rtps;
using ReturnCode_t = eprosima::fastrtps::types::ReturnCode_t;

namespace {

// Counts samples dropped undecodable (their header broken too, so nobody can be answered)
// and logs them at most once a second, so that a flood of garbage cannot flood the log.
class DropLog {
 public:
  DropLog(std::string_view service, const Clock& clock) : service_(service), clock_(clock) {}

  void Dropped(const Status& why) {
    const uint64_t total = ++dropped_;
    const int64_t now = clock_.MonotonicNs();
    int64_t last = last_log_ns_.load();
    if (now - last < 1'000'000'000 && total > 1) return;
    if (!last_log_ns_.compare_exchange_strong(last, now)) return;
    spdlog::warn("event=request_dropped service={} dropped_total={} reason=\"{}\"", service_, total,
                 why.ToString());
  }

 private:
  std::string_view service_;
  const Clock& clock_;
  std::atomic<uint64_t> dropped_{0};
  std::atomic<int64_t> last_log_ns_{0};
};

// Watches the remote participants and writers: logs each DDS Security authentication
// (refused ones as warnings: no certificate of this keystore's CA, or an expired one), and
// under security knows every remote writer's caller by the partitions it announced, which
// access control checked against its signed permissions before it could match. Fast DDS
// reports a writer before pairing it, so its caller is known before its first sample.
class ParticipantWatch final : public dds::DomainParticipantListener {
 public:
  explicit ParticipantWatch(std::string base) : base_(std::move(base)) {}
  // Set once the participant exists: whether it runs DDS Security.
  void set_secure(bool secure) { secure_ = secure; }

  void onParticipantAuthentication(dds::DomainParticipant* /*participant*/,
                                   rtps::ParticipantAuthenticationInfo&& info) override {
    std::ostringstream guid;
    guid << info.guid;
    if (info.status == rtps::ParticipantAuthenticationInfo::AUTHORIZED_PARTICIPANT) {
      spdlog::info("event=authenticated participant={}", guid.str());
    } else {
      spdlog::warn("event=authentication_refused participant={}", guid.str());
    }
  }

  void on_publisher_discovery(dds::DomainParticipant* /*participant*/,
                              rtps::WriterDiscoveryInfo&& info) override {
    const rtps::GUID_t& guid = info.info.guid();
    std::lock_guard lock(mu_);
    switch (info.status) {
      case rtps::WriterDiscoveryInfo::DISCOVERED_WRITER:
      case rtps::WriterDiscoveryInfo::CHANGED_QOS_WRITER: {
        callers_[guid] = AuthenticatedCaller(base_, info.info.m_qos.m_partition.getNames());
        const auto& user_data = info.info.m_qos.m_userData;
        const std::vector<uint8_t> bytes(user_data.begin(), user_data.end());
        if (wire::IsRmwCycloneClient(bytes)) {
          rmw_cyclone_.insert(guid);
        } else {
          rmw_cyclone_.erase(guid);
        }
        break;
      }
      case rtps::WriterDiscoveryInfo::REMOVED_WRITER:
        callers_.erase(guid);
        rmw_cyclone_.erase(guid);
        break;
    }
  }

  // Whether a request's writer announced itself as an rmw_cyclonedds client: its samples
  // carry rmw_cyclonedds's request header (himm/wire/rmw_samples.h).
  bool IsRmwCyclone(const rtps::GUID_t& writer) const {
    std::lock_guard lock(mu_);
    return rmw_cyclone_.contains(writer);
  }

  // The caller behind a request's writer; without security anyone.
  Caller CallerOf(const rtps::GUID_t& writer) const {
    if (!secure_) return Caller{};
    std::lock_guard lock(mu_);
    if (auto it = callers_.find(writer); it != callers_.end()) return it->second;
    Caller unknown;
    unknown.kind = Caller::Kind::kOther;
    unknown.partitions = "<undiscovered writer>";
    return unknown;
  }

 private:
  std::atomic<bool> secure_{false};
  const std::string base_;
  mutable std::mutex mu_;
  std::map<rtps::GUID_t, Caller> callers_;  // GUARDED_BY(mu_)
  std::set<rtps::GUID_t> rmw_cyclone_;      // GUARDED_BY(mu_)
};

// The longest deadline a request may ask for; beyond it the field is garbage, not a wish.
constexpr uint32_t kMaxDeadlineMs = 24u * 3600u * 1000u;

// The request header's fields, checked before anything runs: the reply goes back to
// client_id, so it must name one client the way an id does; request_id 0 is no id at all
// (retries are recognised by it); a deadline is at most a day.
Status CheckHeader(const himm_msgs::msg::RequestHeader& header, const ValidationLimits& limits) {
  Status id = ValidateId(header.client_id(), "header.client_id", limits);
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

// Gets each reply to its requester's reply reader, whatever the requester's DDS vendor.
//
// Two things lose a VOLATILE reply that is simply written. Discovery is not symmetric: a
// client sends its first request as soon as it has matched himmd's request reader, which
// can be before himmd's reply writer has matched the client's reply reader, and a reply
// written then reaches no one. And a reader of another vendor can miss the one heartbeat a
// Fast DDS writer sends on matching (it had not discovered the writer yet); Fast DDS
// ignores the heartbeat request such a reader then sends (count 0) and heartbeats again
// only for unacknowledged data, so the first heartbeat the reader sees comes with the
// reply — and Cyclone DDS takes everything up to a writer's first heartbeat as history a
// VOLATILE reader skips, the reply with it (cyclonedds q_receive.c, handle_Heartbeat).
//
// So the gate knows the writer's matched readers, holds a reply until its requester's
// reader is matched (or the wait is over: it goes out unmatched), and before the first
// reply to a requester participant has the writer send a heartbeat (a MANUAL_BY_TOPIC
// liveliness assertion): a requester that waited for its own matches, as docs/protocol.md
// asks, knows the writer by then and syncs to it before the reply arrives.
class ReplyGate final : public dds::DataWriterListener {
 public:
  // `send(first)` writes one reply; `first` asks for the heartbeat before it.
  using Send = std::function<void(bool first)>;

  ReplyGate(std::string_view service, const Clock& clock, uint32_t wait_ms, WorkerPool& pool)
      : service_(service), clock_(clock), wait_ns_(int64_t{wait_ms} * 1'000'000), pool_(pool) {}

  // Runs `send` now if the requester's reply reader is matched — `reader` when the request
  // named it (rmw_fastrtps and libhimm_client do), else any reader of the participant
  // behind `request_writer` — and otherwise once it is, or when the wait is over.
  void SendWhenMatched(const rtps::GUID_t& reader, const rtps::GUID_t& request_writer, Send send) {
    std::vector<Due> due;
    {
      std::lock_guard lock(mu_);
      const int64_t now = clock_.MonotonicNs();
      TakeExpired(now, due);
      Held h{reader, request_writer.guidPrefix, now + wait_ns_, std::move(send)};
      if (wait_ns_ == 0 || MatchedLocked(reader, h.prefix)) {
        due.push_back(Release(std::move(h)));
      } else {
        spdlog::debug("event=reply_held service={} held={}", service_, held_.size() + 1);
        held_.push_back(std::move(h));
        if (held_.size() > kMaxHeld) {  // a flood of requesters that never match
          due.push_back(Release(std::move(held_.front())));
          held_.pop_front();
        }
      }
    }
    for (Due& d : due) d.send(d.first);
  }

  void on_publication_matched(dds::DataWriter* /*writer*/,
                              const dds::PublicationMatchedStatus& status) override {
    const rtps::GUID_t guid = rtps::iHandle2GUID(status.last_subscription_handle);
    std::vector<Due> due;
    {
      std::lock_guard lock(mu_);
      if (status.current_count_change > 0) {
        matched_.insert(guid);
      } else if (status.current_count_change < 0) {
        if (auto it = matched_.find(guid); it != matched_.end()) matched_.erase(it);
        if (!MatchedLocked(rtps::GUID_t::unknown(), guid.guidPrefix)) {
          primed_.erase(guid.guidPrefix);  // a requester that returns syncs anew
        }
      }
      TakeExpired(clock_.MonotonicNs(), due);
      for (auto it = held_.begin(); it != held_.end();) {
        if (MatchedLocked(it->reader, it->prefix)) {
          due.push_back(Release(std::move(*it)));
          it = held_.erase(it);
        } else {
          ++it;
        }
      }
    }
    if (due.empty()) return;
    // Matching is reported from discovery's thread: the writes go to the workers.
    auto jobs = std::make_shared<std::vector<Due>>(std::move(due));
    if (!pool_.TrySubmit([jobs] {
          for (Due& d : *jobs) d.send(d.first);
        })) {
      for (Due& d : *jobs) d.send(d.first);
    }
  }

 private:
  static constexpr size_t kMaxHeld = 1024;
  struct Held {
    rtps::GUID_t reader;
    rtps::GuidPrefix_t prefix;
    int64_t until_ns;
    Send send;
  };
  struct Due {
    Send send;
    bool first;
  };

  bool MatchedLocked(const rtps::GUID_t& reader, const rtps::GuidPrefix_t& prefix) const {
    if (reader != rtps::GUID_t::unknown()) return matched_.contains(reader);
    auto it = matched_.lower_bound(rtps::GUID_t(prefix, rtps::EntityId_t()));
    return it != matched_.end() && it->guidPrefix == prefix;
  }

  // A reply ready to go; the first to its requester participant brings the heartbeat.
  Due Release(Held h) {
    const bool first = primed_.insert(h.prefix).second;
    return {std::move(h.send), first};
  }

  // Moves the held replies whose wait is over to `due` (they go out unmatched).
  void TakeExpired(int64_t now, std::vector<Due>& due) {
    while (!held_.empty() && held_.front().until_ns <= now) {
      ++unmatched_;
      spdlog::info(
          "event=reply_unmatched service={} unmatched_total={} message=\"the requester's reply "
          "reader did not match within dds.reply_wait_ms; sent anyway\"",
          service_, unmatched_);
      due.push_back(Release(std::move(held_.front())));
      held_.pop_front();
    }
  }

  std::string_view service_;
  const Clock& clock_;
  const int64_t wait_ns_;
  WorkerPool& pool_;
  std::mutex mu_;
  std::multiset<rtps::GUID_t> matched_;  // GUARDED_BY(mu_)
  std::set<rtps::GuidPrefix_t> primed_;  // GUARDED_BY(mu_): requesters sent a heartbeat
  std::deque<Held> held_;                // GUARDED_BY(mu_), oldest first
  uint64_t unmatched_ = 0;               // GUARDED_BY(mu_)
};

// Where a request came from, for its reply: the related identity to write the reply with
// (rmw_fastrtps correlation), the reply reader the request named (unknown when it named
// none) and the request's writer.
struct Requester {
  rtps::SampleIdentity related;
  rtps::GUID_t reply_reader;
  rtps::GUID_t request_writer;
  std::optional<wire::RmwCycloneHeader> rmw_header;  // an rmw_cyclonedds client's, echoed
};

// Type-erased endpoint so the server can hold all of them in one list.
class Endpoint {
 public:
  virtual ~Endpoint() = default;
  virtual void Close() = 0;
};

// Who asked, for the handlers that log or authorise by it.
struct CallContext {
  const std::string& client_id;
  uint64_t request_id = 0;
  const Caller& caller;
};

// Serves one service: takes requests, decodes them with the service's codec, runs the
// handler on the pool and writes the encoded replies.
template <typename Svc>
class ServiceEndpoint final : public Endpoint, public dds::DataReaderListener {
 public:
  using Request = typename Svc::Request;
  using Response = typename Svc::Response;
  using Handler =
      std::function<Result<typename Svc::Reply>(const typename Svc::Query&, const CallContext&)>;

  ServiceEndpoint(dds::DomainParticipant* participant, dds::Publisher* publisher,
                  dds::Subscriber* subscriber, WorkerPool& pool, std::atomic<bool>& accepting,
                  const Clock& clock, const wire::CdrLimits& limits,
                  const ValidationLimits& header_limits, const ParticipantWatch& watch,
                  const dds::DataWriterQos& writer_qos, uint32_t reply_wait_ms, Handler handler)
      : gate_(Svc::kName, clock, reply_wait_ms, pool),
        limits_(limits),
        header_limits_(header_limits),
        writer_qos_(writer_qos),
        clock_(clock),
        drops_(Svc::kName, clock),
        participant_(participant),
        publisher_(publisher),
        subscriber_(subscriber),
        pool_(pool),
        accepting_(accepting),
        watch_(watch),
        handler_(std::move(handler)) {}

  Status Create() {
    dds::TypeSupport req_type(new wire::RequestType<Request, typename Svc::RequestType>(
        limits_, [this](const Status& s) { drops_.Dropped(s); }));
    dds::TypeSupport rep_type(new wire::ReplyType<Response, typename Svc::ResponseType>());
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
    writer_ = publisher_->create_datawriter(rep_topic_, writer_qos_, &gate_,
                                            dds::StatusMask::publication_matched());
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
    // A reply the gate releases on a late match may be writing now: the writer is taken out
    // under the write lock (later writes find none) and deleted after it, so that a
    // discovery thread waiting for the lock cannot hold up the deletion.
    dds::DataWriter* writer = nullptr;
    {
      std::lock_guard lock(write_mu_);
      std::swap(writer, writer_);
    }
    if (writer != nullptr) {
      writer->set_listener(nullptr);
      publisher_->delete_datawriter(writer);
    }
  }

  void on_data_available(dds::DataReader* reader) override {
    while (true) {
      auto sample = std::make_shared<wire::RequestSample<Request>>();
      // The sample's layout follows its writer's middleware: look before taking it.
      dds::SampleInfo info;
      if (reader->get_first_untaken_info(&info) != ReturnCode_t::RETCODE_OK) break;
      sample->strip = watch_.IsRmwCyclone(info.sample_identity.writer_guid());
      if (reader->take_next_sample(sample.get(), &info) != ReturnCode_t::RETCODE_OK) break;
      if (!info.valid_data) continue;
      const Request& request = sample->msg;
      const Status decoded = wire::TakeDecodeError();
      // rmw_fastrtps correlation: the reply's related identity is the request's sample
      // identity, with the writer GUID replaced by the requester's reply-reader GUID when the
      // request carried one.
      Requester related{info.sample_identity, info.related_sample_identity.writer_guid(),
                        info.sample_identity.writer_guid(), sample->header};
      if (related.reply_reader != rtps::GUID_t::unknown()) {
        related.related.writer_guid(related.reply_reader);
      }
      if (!decoded.ok()) {
        Refuse(request, related, decoded.WithContext("request could not be decoded"));
        continue;
      }
      if (Status header = CheckHeader(request.header(), header_limits_); !header.ok()) {
        Refuse(request, related, header);
        continue;
      }
      const int64_t received_ns = clock_.MonotonicNs();
      if (!accepting_.load()) {
        Refuse(request, related, Status::Unavailable("himmd is shutting down; retry on restart"));
        continue;
      }
      const bool queued =
          pool_.TrySubmit([this, sample, related, received_ns,
                           caller = watch_.CallerOf(info.sample_identity.writer_guid())] {
            Execute(sample->msg, caller, related, received_ns);
          });
      if (!queued) {
        Refuse(request, related,
               Status::Unavailable("himmd is busy (" + std::to_string(pool_.capacity()) +
                                   " requests queued); retry with backoff"));
      }
    }
  }

 private:
  // Answers a request that will not run, and says so in the log.
  void Refuse(const Request& request, const Requester& related, const Status& status) {
    spdlog::info("event=request_refused service={} client={} request={} code={} message=\"{}\"",
                 Svc::kName, request.header().client_id(), request.header().request_id(),
                 CodeName(status.code()), status.message());
    Reply(request, related, status, Response());
  }

  void Execute(const Request& request, const Caller& caller, const Requester& related,
               int64_t received_ns) {
    Response response;
    Status status;
    const uint32_t deadline_ms = request.header().deadline_ms();
    const double waited_ms = static_cast<double>(clock_.MonotonicNs() - received_ns) * 1e-6;
    if (deadline_ms != 0 && waited_ms > deadline_ms) {
      status = Status::DeadlineExceeded(
          "request waited " + std::to_string(static_cast<int>(waited_ms)) +
          " ms in the queue, past its deadline of " + std::to_string(deadline_ms) + " ms");
    } else {
      try {
        status = Run(request, caller, response);
      } catch (const std::exception& e) {
        status = Status::Internal(std::string("unexpected error: ") + e.what());
      }
    }
    const double ms = static_cast<double>(clock_.MonotonicNs() - received_ns) * 1e-6;
    if (status.ok()) {
      spdlog::debug("event=request service={} client={} request={} code=OK ms={:.2f}", Svc::kName,
                    request.header().client_id(), request.header().request_id(), ms);
    } else if (status.code() == Code::kPermissionDenied) {
      spdlog::warn("event=denied service={} identity=\"{}\" client={} request={} message=\"{}\"",
                   Svc::kName, caller.ToString(), request.header().client_id(),
                   request.header().request_id(), status.message());
    } else {
      spdlog::info("event=request service={} client={} request={} code={} ms={:.2f} message=\"{}\"",
                   Svc::kName, request.header().client_id(), request.header().request_id(),
                   CodeName(status.code()), ms, status.message());
    }
    Reply(request, related, status, std::move(response));
  }

  // Decodes, handles, encodes; the call's status.
  Status Run(const Request& request, const Caller& caller, Response& response) {
    Result<typename Svc::Query> query = Svc::Decode(request);
    if (!query.ok()) return query.status();
    const CallContext context{request.header().client_id(), request.header().request_id(), caller};
    Result<typename Svc::Reply> reply = handler_(*query, context);
    if (!reply.ok()) return reply.status();
    Svc::Encode(std::move(reply).value(), &response);
    return Status::Ok();
  }

  // Writes the reply once the requester's reply reader is matched (ReplyGate).
  void Reply(const Request& request, const Requester& to, const Status& status, Response response) {
    auto reply = std::make_shared<Response>(std::move(response));
    reply->header().client_id(request.header().client_id());
    reply->header().request_id(request.header().request_id());
    wire::ToWire(status, &reply->status());
    gate_.SendWhenMatched(to.reply_reader, to.request_writer,
                          [this, reply, related = to.related, header = to.rmw_header](bool first) {
                            Write(*reply, related, header, first);
                          });
  }

  // `rmw_header` goes in front of the reply for an rmw_cyclonedds client. `heartbeat_first`:
  // assert the writer's liveliness first, which sends a heartbeat to every matched reader
  // (ReplyGate says why).
  void Write(const Response& reply, const rtps::SampleIdentity& related,
             const std::optional<wire::RmwCycloneHeader>& rmw_header, bool heartbeat_first) {
    rtps::WriteParams params;
    params.related_sample_identity(related);
    wire::ReplySample<Response> sample{&reply, rmw_header};
    std::lock_guard lock(write_mu_);
    if (writer_ != nullptr && heartbeat_first) writer_->assert_liveliness();
    if (writer_ == nullptr || !writer_->write(&sample, params)) {
      spdlog::warn("event=reply_failed service={} client={} request={}", Svc::kName,
                   reply.header().client_id(), reply.header().request_id());
    }
  }

  ReplyGate gate_;  // before the writer it listens to
  wire::CdrLimits limits_;
  const ValidationLimits& header_limits_;
  dds::DataWriterQos writer_qos_;
  const Clock& clock_;  // measures queue time against the request's deadline
  DropLog drops_;
  dds::DomainParticipant* participant_;
  dds::Publisher* publisher_;
  dds::Subscriber* subscriber_;
  WorkerPool& pool_;
  std::atomic<bool>& accepting_;
  const ParticipantWatch& watch_;
  Handler handler_;
  dds::Topic* req_topic_ = nullptr;
  dds::Topic* rep_topic_ = nullptr;
  dds::DataWriter* writer_ = nullptr;
  dds::DataReader* reader_ = nullptr;
  std::mutex write_mu_;
};

// One topic himmd publishes and its writer: made together, deleted together.
class PublishedTopic {
 public:
  // `what` names the topic in errors ("change-event").
  Status Create(dds::DomainParticipant* participant, dds::Publisher* publisher,
                dds::TypeSupport type, const std::string& name, const dds::DataWriterQos& qos,
                const std::string& what) {
    if (type.register_type(participant) != ReturnCode_t::RETCODE_OK) {
      return Status::Internal("cannot register the " + what + " type");
    }
    topic_ = participant->create_topic(name, type.get_type_name(), dds::TOPIC_QOS_DEFAULT);
    if (topic_ == nullptr) return Status::Internal("cannot create the " + what + " topic");
    participant_ = participant;
    publisher_ = publisher;
    writer_ = publisher->create_datawriter(topic_, qos);
    if (writer_ == nullptr) return Status::Internal("cannot create the " + what + " writer");
    return Status::Ok();
  }
  // False when there is no writer or the write failed.
  bool Write(void* sample) { return writer_ != nullptr && writer_->write(sample); }
  void Close() {
    if (writer_ != nullptr) publisher_->delete_datawriter(writer_);
    if (topic_ != nullptr) participant_->delete_topic(topic_);
    writer_ = nullptr;
    topic_ = nullptr;
  }

 private:
  dds::DomainParticipant* participant_ = nullptr;
  dds::Publisher* publisher_ = nullptr;
  dds::Topic* topic_ = nullptr;
  dds::DataWriter* writer_ = nullptr;
};

// The change-event topic (docs/protocol.md, "Change events"): numbers, stamps with the run
// and writes each change MemoryService reports, in commit order.
class EventTopic {
 public:
  Status Create(dds::DomainParticipant* participant, dds::Publisher* publisher,
                const wire::DdsOptions& options, int64_t server_start_ns) {
    server_start_ns_ = server_start_ns;
    std::lock_guard lock(mu_);
    return topic_.Create(
        participant, publisher, dds::TypeSupport(new himm_msgs::msg::MemoryEventPubSubType()),
        wire::kEventTopic, wire::TopicWriterQos(options, wire::kEventHistoryDepth), "change-event");
  }

  void Publish(MemoryEvent e) {
    std::lock_guard lock(mu_);
    e.sequence = next_++;
    e.server_start_ns = server_start_ns_;
    himm_msgs::msg::MemoryEvent sample;
    wire::ToWire(e, &sample);
    if (!topic_.Write(&sample)) {
      spdlog::warn("event=change_event_failed sequence={} kind={}", e.sequence, ToString(e.kind));
    }
  }

  void Close() {
    std::lock_guard lock(mu_);
    topic_.Close();
  }

 private:
  std::mutex mu_;
  uint64_t next_ = 1;  // GUARDED_BY(mu_)
  int64_t server_start_ns_ = 0;
  PublishedTopic topic_;  // GUARDED_BY(mu_)
};

// The request queue behind the DDS edge, as ServerStatus and /diagnostics report it.
ServerInfo::Queue RequestQueue(const WorkerPool& pool) {
  return {"requests", static_cast<uint32_t>(pool.depth()), static_cast<uint32_t>(pool.capacity())};
}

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
      std::lock_guard lock(mu_);
      stopping_ = true;
    }
    cv_.notify_all();
    if (thread_.joinable()) thread_.join();
    topic_.Close();
  }

 private:
  void Loop(MemoryService& service, const WorkerPool& pool, const Clock& clock) {
    std::unique_lock lock(mu_);
    while (!stopping_) {
      lock.unlock();
      Publish(service.Diagnose({RequestQueue(pool)}), clock.NowNs());
      lock.lock();
      cv_.wait_for(lock, std::chrono::milliseconds(kPeriodMs), [&] { return stopping_; });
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
  std::mutex mu_;
  std::condition_variable cv_;
  bool stopping_ = false;  // GUARDED_BY(mu_)
  std::thread thread_;
};

}  // namespace

struct DdsServer::Impl {
  dds::DomainParticipant* participant = nullptr;
  dds::Publisher* publisher = nullptr;
  dds::Subscriber* subscriber = nullptr;
  std::atomic<bool> accepting{true};
  std::unique_ptr<ParticipantWatch> watch;
  std::vector<std::unique_ptr<Endpoint>> endpoints;
  EventTopic events;
  DiagnosticsTopic diagnostics;
  Status first_error;  // of the Serve calls

  wire::CdrLimits small_requests;
  wire::CdrLimits bulk_requests;
  ValidationLimits limits;  // of the request headers
  uint32_t reply_wait_ms = 0;
  dds::DataWriterQos writer_qos;  // of every reply writer
  WorkerPool* pool = nullptr;
  MemoryService* service = nullptr;
  const Clock* clock = nullptr;

  // Serves `Svc` with `handler`: a MemoryService member taking the service's Query, or any
  // callable taking the Query and, optionally, the CallContext.
  template <typename Svc, typename F>
  void Serve(F handler) {
    using Query = typename Svc::Query;
    typename ServiceEndpoint<Svc>::Handler h;
    if constexpr (std::is_member_function_pointer_v<F>) {
      h = [s = service, handler](const Query& q, const CallContext&) { return (s->*handler)(q); };
    } else if constexpr (std::is_invocable_v<F, const Query&, const CallContext&>) {
      h = std::move(handler);
    } else {
      h = [handler](const Query& q, const CallContext&) { return handler(q); };
    }
    if (!first_error.ok()) return;
    auto ep = std::make_unique<ServiceEndpoint<Svc>>(
        participant, publisher, subscriber, *pool, accepting, *clock,
        Svc::kBulkRequest ? bulk_requests : small_requests, limits, *watch, writer_qos,
        reply_wait_ms, std::move(h));
    first_error = ep->Create();
    endpoints.push_back(std::move(ep));
  }

  // The service table: every service of wire::AllServices, one line each.
  Status ServeAll();
};

Status DdsServer::Impl::ServeAll() {
  using namespace himm::wire;  // NOLINT: the service declarations
  MemoryService& m = *service;
  const AccessPolicy& access = m.access();
  Serve<BeginEpisodeService>([&](const Episode& e, const CallContext& c) -> Result<BeginResult> {
    HIMM_RETURN_IF_ERROR(access.MayBegin(c.caller, e));
    return m.BeginEpisode(e);
  });
  Serve<EndEpisodeService>([&](const EndEpisodeQuery& q, const CallContext& c) -> Result<bool> {
    HIMM_RETURN_IF_ERROR(access.MayWrite(c.caller, EndEpisodeService::kName, q.episode_id));
    return m.EndEpisode(q.episode_id, q.end_ns, q.outcome);
  });
  Serve<GetEpisodeService>(&MemoryService::GetEpisode);
  Serve<ListEpisodesService>(&MemoryService::ListEpisodes);
  Serve<DeleteEpisodeService>([&](const EpisodeId& id, const CallContext& c) -> Result<Count> {
    HIMM_RETURN_IF_ERROR(access.MayAdminister(c.caller, DeleteEpisodeService::kName));
    HIMM_ASSIGN_OR_RETURN(Count n, m.DeleteEpisode(id));
    spdlog::info("event=episode_deleted episode={} observations={} client={} identity=\"{}\"", id,
                 n, c.client_id, c.caller.ToString());
    return n;
  });
  Serve<IngestObservationService>([&](const Observation& o,
                                      const CallContext& c) -> Result<IngestResult> {
    HIMM_RETURN_IF_ERROR(access.MayWrite(c.caller, IngestObservationService::kName, o.episode_id));
    return m.IngestObservation(o);
  });
  Serve<GetObservationService>([&m](const ObservationQuery& q) {
    return m.GetObservation(q.episode_id, q.step, q.include_images, q.at_or_after);
  });
  Serve<ServerStatusService>([&m, p = pool](CheckIntegrity check) -> Result<ServerInfo> {
    HIMM_ASSIGN_OR_RETURN(ServerInfo info, m.ServerStatus(check));
    info.queues.insert(info.queues.begin(), RequestQueue(*p));
    return info;
  });
  Serve<GetMapService>(&MemoryService::GetMap);
  Serve<DecomposeService>(&MemoryService::Decompose);
  Serve<QueryRegionsService>(&MemoryService::QueryRegions);
  Serve<RecallService>(&MemoryService::Recall);
  Serve<PruneFrontiersService>(&MemoryService::PruneFrontiers);
  Serve<ExtractRulesService>(
      [&](const EpisodeId& id, const CallContext& c) -> Result<ExtractionResult> {
        HIMM_RETURN_IF_ERROR(access.MayAdminister(c.caller, ExtractRulesService::kName));
        return m.ExtractRules(id);
      });
  Serve<QueryRulesService>(&MemoryService::QueryRules);
  Serve<ListRulesService>([&m](const RuleFilter& f) { return m.ListRules(f.category, f.key); });
  Serve<GetRuleService>(&MemoryService::GetRule);
  Serve<DeleteRuleService>([&](const wire::RuleId& id, const CallContext& c) -> Result<Deleted> {
    HIMM_RETURN_IF_ERROR(access.MayAdminister(c.caller, DeleteRuleService::kName));
    HIMM_ASSIGN_OR_RETURN(Deleted deleted, m.DeleteRule(id));
    if (deleted) {
      spdlog::info("event=rule_deleted rule={} client={} identity=\"{}\"", id, c.client_id,
                   c.caller.ToString());
    }
    return deleted;
  });
  Serve<ImportRulesService>([&](const Rules& rules, const CallContext& c) -> Result<ImportResult> {
    HIMM_RETURN_IF_ERROR(access.MayAdminister(c.caller, ImportRulesService::kName));
    HIMM_ASSIGN_OR_RETURN(Count added, m.ImportRules(rules));
    return ImportResult{added, static_cast<Count>(rules.size()) - added};
  });
  Serve<BackupDatabaseService>(
      [&](const BackupPath& path, const CallContext& c) -> Result<BackupResult> {
        HIMM_RETURN_IF_ERROR(access.MayAdminister(c.caller, BackupDatabaseService::kName));
        return m.BackupDatabase(path);
      });
  if (first_error.ok() && endpoints.size() != std::tuple_size_v<AllServices>) {
    return Status::Internal("the service table serves " + std::to_string(endpoints.size()) +
                            " of " + std::to_string(std::tuple_size_v<AllServices>) + " services");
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
  wire::DeleteParticipant(impl_->participant);
  impl_->participant = nullptr;
}

Result<std::unique_ptr<DdsServer>> DdsServer::Start(const wire::DdsOptions& options,
                                                    const ValidationLimits& limits,
                                                    MemoryService& service, WorkerPool& pool,
                                                    const Clock& clock) {
  auto impl = std::make_unique<Impl>();
  impl->small_requests.max_bytes = limits.max_request_bytes;
  impl->bulk_requests.max_bytes = limits.max_bulk_request_bytes;
  impl->limits = limits;
  impl->reply_wait_ms = options.reply_wait_ms;
  impl->pool = &pool;
  impl->service = &service;
  impl->clock = &clock;
  impl->writer_qos = wire::ServiceWriterQos(options);
  // Liveliness asserted by hand, with no lease: assert_liveliness() then sends a heartbeat
  // (ReplyGate). Offered MANUAL_BY_TOPIC matches every requested kind.
  impl->writer_qos.liveliness().kind = dds::MANUAL_BY_TOPIC_LIVELINESS_QOS;
  impl->watch = std::make_unique<ParticipantWatch>(options.partition);
  HIMM_ASSIGN_OR_RETURN(impl->participant,
                        wire::CreateParticipant(options, "himmd", impl->watch.get()));
  std::unique_ptr<DdsServer> server(new DdsServer(std::move(impl)));
  Impl& s = *server->impl_;
  const bool secure = wire::UsesSecurity(s.participant);
  s.watch->set_secure(secure);
  dds::PublisherQos pub_qos = dds::PUBLISHER_QOS_DEFAULT;
  dds::SubscriberQos sub_qos = dds::SUBSCRIBER_QOS_DEFAULT;
  wire::DdsOptions served = options;
  served.security.enable = secure;
  wire::SetPartitions(wire::ServerPartitions(served), pub_qos, sub_qos);
  s.publisher = s.participant->create_publisher(pub_qos);
  s.subscriber = s.participant->create_subscriber(sub_qos);
  if (s.publisher == nullptr || s.subscriber == nullptr) {
    return Status::Internal("cannot create the DDS publisher and subscriber");
  }
  // Events first: a change made by the first request served is published.
  HIMM_RETURN_IF_ERROR(s.events.Create(s.participant, s.publisher, options, clock.NowNs()));
  service.SetEventSink([&events = s.events](MemoryEvent e) { events.Publish(std::move(e)); });
  HIMM_RETURN_IF_ERROR(s.ServeAll());
  HIMM_RETURN_IF_ERROR(
      s.diagnostics.Create(s.participant, s.publisher, options, service, pool, clock));
  return server;
}

}  // namespace himm::server
