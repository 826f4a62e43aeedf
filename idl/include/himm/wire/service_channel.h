#pragma once

// A ROS 2 service's DDS endpoints, as both of ROS 2's common middlewares lay them out:
// the request reader and the reply writer of one service (Channel), with the ReplyGate
// that gets each reply to its requester whatever its vendor, and who announced
// rmw_cyclonedds's layout (RmwCycloneWriters). himmd serves its services through them, and
// himm-recorder its begin and end services on the robot's domain.

#include <spdlog/spdlog.h>

#include <fastdds/rtps/common/InstanceHandle.h>
#include <fastdds/rtps/common/WriteParams.h>
#include <fastdds/rtps/writer/WriterDiscoveryInfo.h>
#include <atomic>
#include <deque>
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
#include <set>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "himm/common/clock.h"
#include "himm/common/mutex.h"
#include "himm/wire/checked_type.h"
#include "himm/wire/dds.h"
#include "himm/wire/rmw_samples.h"

namespace himm::wire::rosrpc {

namespace dds = eprosima::fastdds::dds;
namespace rtps = eprosima::fastrtps::rtps;
using ReturnCode_t = eprosima::fastrtps::types::ReturnCode_t;

// The remote writers that announced rmw_cyclonedds's "clientid=" in their user data: their
// requests carry its header. Fed from a participant listener's writer discovery.
class RmwCycloneWriters {
 public:
  void Discovered(const rtps::WriterDiscoveryInfo& info) {
    const rtps::GUID_t& guid = info.info.guid();
    MutexLock lock(mu_);
    if (info.status == rtps::WriterDiscoveryInfo::REMOVED_WRITER) {
      writers_.erase(guid);
      return;
    }
    const auto& user_data = info.info.m_qos.m_userData;
    const std::vector<uint8_t> bytes(user_data.begin(), user_data.end());
    if (IsRmwCycloneClient(bytes)) {
      writers_.insert(guid);
    } else {
      writers_.erase(guid);
    }
  }
  bool Contains(const rtps::GUID_t& writer) const {
    MutexLock lock(mu_);
    return writers_.contains(writer);
  }

 private:
  mutable Mutex mu_;
  std::set<rtps::GUID_t> writers_ HIMM_GUARDED_BY(mu_);
};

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
  // Runs a job off the calling (discovery) thread; false when it cannot, and the job runs
  // on the calling thread instead.
  using Defer = std::function<bool(std::function<void()>)>;

  ReplyGate(std::string_view service, const Clock& clock, uint32_t wait_ms, Defer defer)
      : service_(service),
        clock_(clock),
        wait_ns_(int64_t{wait_ms} * 1'000'000),
        defer_(std::move(defer)) {}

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
    // Matching is reported from discovery's thread: the writes go elsewhere when they can.
    auto jobs = std::make_shared<std::vector<Due>>(std::move(due));
    auto send_all = [jobs] {
      for (Due& d : *jobs) d.send(d.first);
    };
    if (!defer_ || !defer_(send_all)) send_all();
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
  Defer defer_;
  Mutex mu_;
  std::multiset<rtps::GUID_t> matched_ HIMM_GUARDED_BY(mu_);
  std::set<rtps::GuidPrefix_t> primed_ HIMM_GUARDED_BY(mu_);  // requesters sent a heartbeat
  std::deque<Held> held_ HIMM_GUARDED_BY(mu_);                // oldest first
  uint64_t unmatched_ HIMM_GUARDED_BY(mu_) = 0;
};

// Where a request came from, for its reply: the related identity to write the reply with
// (rmw_fastrtps correlation), the reply reader the request named (unknown when it named
// none), the request's writer, and an rmw_cyclonedds client's request header, echoed.
struct Requester {
  rtps::SampleIdentity related;
  rtps::GUID_t reply_reader;
  rtps::GUID_t request_writer;
  std::optional<RmwCycloneHeader> rmw_header;
};

// What every service channel of a participant is made with.
struct Side {
  dds::DomainParticipant* participant = nullptr;
  dds::Publisher* publisher = nullptr;
  dds::Subscriber* subscriber = nullptr;
  const Clock* clock = nullptr;
  const RmwCycloneWriters* rmw_cyclone = nullptr;  // who speaks rmw_cyclonedds's layout
  dds::DataWriterQos reply_qos;                    // of every reply writer
  uint32_t reply_wait_ms = 0;                      // how long a ReplyGate holds a reply
  ReplyGate::Defer defer;                          // for the ReplyGate's late writes
  std::string prefix = "/himm/";                   // of the ROS 2 service names
};

// The reply writers' QoS (ReplyWriterQos) with liveliness asserted by hand and no lease:
// assert_liveliness() then sends a heartbeat (ReplyGate). Offered MANUAL_BY_TOPIC matches
// every requested kind.
inline dds::DataWriterQos GatedReplyQos(const DdsOptions& options) {
  dds::DataWriterQos qos = ReplyWriterQos(options);
  qos.liveliness().kind = dds::MANUAL_BY_TOPIC_LIVELINESS_QOS;
  return qos;
}

// One service's DDS endpoints: the request reader, which looks at each sample's writer
// before taking it (an rmw_cyclonedds request carries a header to take off), and the reply
// writer behind its ReplyGate. What a request asks is its user's business: the channel
// hands each sample taken, with the check's verdict and where it came from, to `on_request`
// on the DDS thread, and writes the replies it is given.
template <typename Request, typename RequestBase, typename Response, typename ResponseBase>
class Channel final : public dds::DataReaderListener {
 public:
  using Sample = RequestSample<Request>;
  // `decoded`: OK, or why the sample failed the checks (only its header or goal id is set).
  using OnRequest =
      std::function<void(std::shared_ptr<Sample> sample, const Status& decoded, Requester from)>;

  // `name`: the ROS 2 service name below side.prefix ("recall", "begin_episode").
  Channel(std::string name, const Side& side, const CdrLimits& limits, OnRequest on_request)
      : name_(std::move(name)),
        side_(side),
        limits_(limits),
        gate_(name_, *side.clock, side.reply_wait_ms, side.defer),
        drops_(name_, *side.clock),
        on_request_(std::move(on_request)) {}

  const std::string& name() const { return name_; }

  Status Create() {
    dds::TypeSupport req_type(new RequestType<Request, RequestBase>(
        limits_, [this](const Status& s) { drops_.Dropped(s); }));
    dds::TypeSupport rep_type(new ReplyType<Response, ResponseBase>());
    if (req_type.register_type(side_.participant) != ReturnCode_t::RETCODE_OK ||
        rep_type.register_type(side_.participant) != ReturnCode_t::RETCODE_OK) {
      return Status::Internal("cannot register the types of " + name_);
    }
    req_topic_ = side_.participant->create_topic(RosRequestTopic(side_.prefix + name_), req_type.get_type_name(),
                                                 dds::TOPIC_QOS_DEFAULT);
    rep_topic_ = side_.participant->create_topic(RosReplyTopic(side_.prefix + name_), rep_type.get_type_name(),
                                                 dds::TOPIC_QOS_DEFAULT);
    if (req_topic_ == nullptr || rep_topic_ == nullptr) {
      return Status::Internal("cannot create the topics of " + name_);
    }
    writer_ = side_.publisher->create_datawriter(rep_topic_, side_.reply_qos, &gate_,
                                                 dds::StatusMask::publication_matched());
    reader_ = side_.subscriber->create_datareader(req_topic_, ServiceReaderQos(), this);
    if (writer_ == nullptr || reader_ == nullptr) {
      return Status::Internal("cannot create the endpoints of " + name_);
    }
    return Status::Ok();
  }

  void Close() {
    if (reader_ != nullptr) {
      reader_->set_listener(nullptr);
      side_.subscriber->delete_datareader(reader_);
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
      side_.publisher->delete_datawriter(writer);
    }
  }

  void on_data_available(dds::DataReader* reader) override {
    while (true) {
      auto sample = std::make_shared<Sample>();
      // The sample's layout follows its writer's middleware: look before taking it.
      dds::SampleInfo info;
      if (reader->get_first_untaken_info(&info) != ReturnCode_t::RETCODE_OK) break;
      sample->strip = side_.rmw_cyclone != nullptr &&
                      side_.rmw_cyclone->Contains(info.sample_identity.writer_guid());
      if (reader->take_next_sample(sample.get(), &info) != ReturnCode_t::RETCODE_OK) break;
      if (!info.valid_data) continue;
      const Status decoded = TakeDecodeError();
      // rmw_fastrtps correlation: the reply's related identity is the request's sample
      // identity, with the writer GUID replaced by the requester's reply-reader GUID when the
      // request carried one.
      Requester from{info.sample_identity, info.related_sample_identity.writer_guid(),
                     info.sample_identity.writer_guid(), sample->header};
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
             const std::optional<RmwCycloneHeader>& rmw_header, bool heartbeat_first) {
    rtps::WriteParams params;
    params.related_sample_identity(related);
    ReplySample<Response> sample{&reply, rmw_header};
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
  const Side& side_;
  CdrLimits limits_;
  ReplyGate gate_;  // before the writer it listens to
  DropLog drops_;
  OnRequest on_request_;
  dds::Topic* req_topic_ = nullptr;
  dds::Topic* rep_topic_ = nullptr;
  dds::DataWriter* writer_ = nullptr;
  dds::DataReader* reader_ = nullptr;
  Mutex write_mu_;
};

}  // namespace himm::wire::rosrpc
