#pragma once

// The pieces of himmd's DDS edge that its services and actions share (internal to
// server/dds): who is on the other end (ParticipantWatch), one service's endpoints
// (ServiceChannel, with the ReplyGate that gets each reply to its requester whatever its
// vendor), and the topics himmd publishes (PublishedTopic).

#include <spdlog/spdlog.h>

#include <fastdds/rtps/common/InstanceHandle.h>
#include <fastdds/rtps/common/WriteParams.h>
#include <fastdds/rtps/writer/WriterDiscoveryInfo.h>
#include <atomic>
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
#include <memory>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "himm/common/clock.h"
#include "himm/common/mutex.h"
#include "himm/server/access_policy.h"
#include "himm/server/worker_pool.h"
#include "himm/wire/checked_type.h"
#include "himm/wire/dds.h"
#include "himm/wire/rmw_samples.h"

namespace himm::server::edge {

namespace dds = eprosima::fastdds::dds;
namespace rtps = eprosima::fastrtps::rtps;
using ReturnCode_t = eprosima::fastrtps::types::ReturnCode_t;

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
  // Set once this himmd serves: another himmd that appears on its partition from then on is
  // logged (it refuses to start unless both allow other servers).
  void set_serving() { serving_ = true; }
  const wire::ServerDirectory& servers() const { return servers_; }

  void on_participant_discovery(dds::DomainParticipant* /*participant*/,
                                rtps::ParticipantDiscoveryInfo&& info) override {
    if (!servers_.Discovered(info) || !serving_) return;
    for (const wire::ServerAnnouncement& other : servers_.InPartition(base_)) {
      spdlog::warn(
          "event=other_server partition=\"{}\" other=\"{}\" reason=\"another himmd answers on "
          "this domain and partition: clients get answers from both, each with its own "
          "memory\"",
          base_, other.Describe());
    }
  }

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
    MutexLock lock(mu_);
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
    MutexLock lock(mu_);
    return rmw_cyclone_.contains(writer);
  }

  // The caller behind a request's writer; without security anyone.
  Caller CallerOf(const rtps::GUID_t& writer) const {
    if (!secure_) return Caller{};
    MutexLock lock(mu_);
    if (auto it = callers_.find(writer); it != callers_.end()) return it->second;
    Caller unknown;
    unknown.kind = Caller::Kind::kOther;
    unknown.partitions = "<undiscovered writer>";
    return unknown;
  }

 private:
  std::atomic<bool> secure_{false};
  std::atomic<bool> serving_{false};
  wire::ServerDirectory servers_;
  const std::string base_;
  mutable Mutex mu_;
  std::map<rtps::GUID_t, Caller> callers_ HIMM_GUARDED_BY(mu_);
  std::set<rtps::GUID_t> rmw_cyclone_ HIMM_GUARDED_BY(mu_);
};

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
      MutexLock lock(mu_);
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
      MutexLock lock(mu_);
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

  bool MatchedLocked(const rtps::GUID_t& reader, const rtps::GuidPrefix_t& prefix) const
      HIMM_REQUIRES(mu_) {
    if (reader != rtps::GUID_t::unknown()) return matched_.contains(reader);
    auto it = matched_.lower_bound(rtps::GUID_t(prefix, rtps::EntityId_t()));
    return it != matched_.end() && it->guidPrefix == prefix;
  }

  // A reply ready to go; the first to its requester participant brings the heartbeat.
  Due Release(Held h) HIMM_REQUIRES(mu_) {
    const bool first = primed_.insert(h.prefix).second;
    return {std::move(h.send), first};
  }

  // Moves the held replies whose wait is over to `due` (they go out unmatched).
  void TakeExpired(int64_t now, std::vector<Due>& due) HIMM_REQUIRES(mu_) {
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
  Mutex mu_;
  std::multiset<rtps::GUID_t> matched_ HIMM_GUARDED_BY(mu_);
  std::set<rtps::GuidPrefix_t> primed_ HIMM_GUARDED_BY(mu_);  // requesters sent a heartbeat
  std::deque<Held> held_ HIMM_GUARDED_BY(mu_);                // oldest first
  uint64_t unmatched_ HIMM_GUARDED_BY(mu_) = 0;
};

// Where a request came from, for its reply: the related identity to write the reply with
// (rmw_fastrtps correlation), the reply reader the request named (unknown when it named
// none) and the request's writer; and who sent it, for the handlers that authorise by it.
struct Requester {
  rtps::SampleIdentity related;
  rtps::GUID_t reply_reader;
  rtps::GUID_t request_writer;
  std::optional<wire::RmwCycloneHeader> rmw_header;  // an rmw_cyclonedds client's, echoed
  Caller caller;
};

// Type-erased endpoint so the server can hold all of them in one list.
class Endpoint {
 public:
  virtual ~Endpoint() = default;
  virtual void Close() = 0;
};

// What every endpoint of the edge is made with.
struct Edge {
  dds::DomainParticipant* participant = nullptr;
  dds::Publisher* publisher = nullptr;
  dds::Subscriber* subscriber = nullptr;
  WorkerPool* pool = nullptr;
  const Clock* clock = nullptr;
  const ParticipantWatch* watch = nullptr;
  const std::atomic<bool>* accepting = nullptr;  // false once himmd is shutting down
  dds::DataWriterQos reply_qos;                  // of every reply writer
  uint32_t reply_wait_ms = 0;                    // dds.reply_wait_ms, for the ReplyGate
};

// One service's DDS endpoints: the request reader, which looks at each sample's writer
// before taking it (an rmw_cyclonedds request carries a header to take off), and the reply
// writer behind its ReplyGate. What a request asks is its user's business: the channel
// hands each sample taken, with the check's verdict and where it came from, to `on_request`
// on the DDS thread, and writes the replies it is given.
template <typename Request, typename RequestBase, typename Response, typename ResponseBase>
class ServiceChannel final : public dds::DataReaderListener {
 public:
  using Sample = wire::RequestSample<Request>;
  // `decoded`: OK, or why the sample failed the checks (only its header or goal id is set).
  using OnRequest =
      std::function<void(std::shared_ptr<Sample> sample, const Status& decoded, Requester from)>;

  // `name`: the ROS 2 service name below /himm ("recall", "distill_rules/_action/send_goal").
  ServiceChannel(std::string name, const Edge& edge, const wire::CdrLimits& limits,
                 OnRequest on_request)
      : name_(std::move(name)),
        edge_(edge),
        limits_(limits),
        gate_(name_, *edge.clock, edge.reply_wait_ms, *edge.pool),
        drops_(name_, *edge.clock),
        on_request_(std::move(on_request)) {}

  const std::string& name() const { return name_; }

  Status Create() {
    dds::TypeSupport req_type(new wire::RequestType<Request, RequestBase>(
        limits_, [this](const Status& s) { drops_.Dropped(s); }));
    dds::TypeSupport rep_type(new wire::ReplyType<Response, ResponseBase>());
    if (req_type.register_type(edge_.participant) != ReturnCode_t::RETCODE_OK ||
        rep_type.register_type(edge_.participant) != ReturnCode_t::RETCODE_OK) {
      return Status::Internal("cannot register the types of " + name_);
    }
    req_topic_ = edge_.participant->create_topic(wire::RequestTopic(name_),
                                                 req_type.get_type_name(), dds::TOPIC_QOS_DEFAULT);
    rep_topic_ = edge_.participant->create_topic(wire::ReplyTopic(name_), rep_type.get_type_name(),
                                                 dds::TOPIC_QOS_DEFAULT);
    if (req_topic_ == nullptr || rep_topic_ == nullptr) {
      return Status::Internal("cannot create the topics of " + name_);
    }
    writer_ = edge_.publisher->create_datawriter(rep_topic_, edge_.reply_qos, &gate_,
                                                 dds::StatusMask::publication_matched());
    reader_ = edge_.subscriber->create_datareader(req_topic_, wire::ServiceReaderQos(), this);
    if (writer_ == nullptr || reader_ == nullptr) {
      return Status::Internal("cannot create the endpoints of " + name_);
    }
    return Status::Ok();
  }

  void Close() {
    if (reader_ != nullptr) {
      reader_->set_listener(nullptr);
      edge_.subscriber->delete_datareader(reader_);
      reader_ = nullptr;
    }
    // A reply the gate releases on a late match may be writing now: the writer is taken out
    // under the write lock (later writes find none) and deleted after it, so that a
    // discovery thread waiting for the lock cannot hold up the deletion.
    dds::DataWriter* writer = nullptr;
    {
      MutexLock lock(write_mu_);
      std::swap(writer, writer_);
    }
    if (writer != nullptr) {
      writer->set_listener(nullptr);
      edge_.publisher->delete_datawriter(writer);
    }
  }

  void on_data_available(dds::DataReader* reader) override {
    while (true) {
      auto sample = std::make_shared<Sample>();
      // The sample's layout follows its writer's middleware: look before taking it.
      dds::SampleInfo info;
      if (reader->get_first_untaken_info(&info) != ReturnCode_t::RETCODE_OK) break;
      sample->strip = edge_.watch->IsRmwCyclone(info.sample_identity.writer_guid());
      if (reader->take_next_sample(sample.get(), &info) != ReturnCode_t::RETCODE_OK) break;
      if (!info.valid_data) continue;
      const Status decoded = wire::TakeDecodeError();
      // rmw_fastrtps correlation: the reply's related identity is the request's sample
      // identity, with the writer GUID replaced by the requester's reply-reader GUID when the
      // request carried one.
      Requester from{info.sample_identity, info.related_sample_identity.writer_guid(),
                     info.sample_identity.writer_guid(), sample->header,
                     edge_.watch->CallerOf(info.sample_identity.writer_guid())};
      if (from.reply_reader != rtps::GUID_t::unknown()) {
        from.related.writer_guid(from.reply_reader);
      }
      on_request_(std::move(sample), decoded, std::move(from));
    }
  }

  // Writes `reply` to `to` once its reply reader is matched (ReplyGate).
  void Reply(const Requester& to, std::shared_ptr<const Response> reply) {
    gate_.SendWhenMatched(to.reply_reader, to.request_writer,
                          [this, reply, related = to.related, header = to.rmw_header](bool first) {
                            Write(*reply, related, header, first);
                          });
  }

 private:
  // `rmw_header` goes in front of the reply for an rmw_cyclonedds client. `heartbeat_first`:
  // assert the writer's liveliness first, which sends a heartbeat to every matched reader
  // (ReplyGate says why).
  void Write(const Response& reply, const rtps::SampleIdentity& related,
             const std::optional<wire::RmwCycloneHeader>& rmw_header, bool heartbeat_first) {
    rtps::WriteParams params;
    params.related_sample_identity(related);
    wire::ReplySample<Response> sample{&reply, rmw_header};
    MutexLock lock(write_mu_);
    if (writer_ != nullptr && heartbeat_first) writer_->assert_liveliness();
    if (writer_ != nullptr && writer_->write(&sample, params)) return;
    // The call in the log: a himm reply's ids, else (an action's) the request's number.
    if constexpr (requires { reply.header().client_id(); }) {
      spdlog::warn("event=reply_failed service={} client={} request={}", name_,
                   reply.header().client_id(), reply.header().request_id());
    } else {
      spdlog::warn("event=reply_failed service={} request_sequence={}", name_,
                   related.sequence_number().to64long());
    }
  }

  const std::string name_;
  const Edge& edge_;
  wire::CdrLimits limits_;
  ReplyGate gate_;  // before the writer it listens to
  DropLog drops_;
  OnRequest on_request_;
  dds::Topic* req_topic_ = nullptr;
  dds::Topic* rep_topic_ = nullptr;
  dds::DataWriter* writer_ = nullptr;
  dds::DataReader* reader_ = nullptr;
  Mutex write_mu_;
};

// One topic himmd publishes and its writer: made together, deleted together.
class PublishedTopic {
 public:
  // `what` names the topic in errors ("change-event"); `listener`, when given, hears the
  // writer's matches.
  Status Create(dds::DomainParticipant* participant, dds::Publisher* publisher,
                dds::TypeSupport type, const std::string& name, const dds::DataWriterQos& qos,
                const std::string& what, dds::DataWriterListener* listener = nullptr) {
    if (type.register_type(participant) != ReturnCode_t::RETCODE_OK) {
      return Status::Internal("cannot register the " + what + " type");
    }
    topic_ = participant->create_topic(name, type.get_type_name(), dds::TOPIC_QOS_DEFAULT);
    if (topic_ == nullptr) return Status::Internal("cannot create the " + what + " topic");
    participant_ = participant;
    publisher_ = publisher;
    writer_ = publisher->create_datawriter(
        topic_, qos, listener,
        listener != nullptr ? dds::StatusMask::publication_matched() : dds::StatusMask::none());
    if (writer_ == nullptr) return Status::Internal("cannot create the " + what + " writer");
    return Status::Ok();
  }
  // False when there is no writer or the write failed.
  bool Write(void* sample) { return writer_ != nullptr && writer_->write(sample); }
  // Waits up to `ms` until every matched reader has acknowledged every sample written.
  bool WaitForAcknowledgments(int ms) {
    return writer_ != nullptr &&
           writer_->wait_for_acknowledgments(eprosima::fastrtps::Duration_t(
               ms / 1000, (ms % 1000) * 1'000'000u)) == ReturnCode_t::RETCODE_OK;
  }
  void Close() {
    if (writer_ != nullptr) writer_->set_listener(nullptr);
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

}  // namespace himm::server::edge
