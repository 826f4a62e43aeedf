#pragma once

// The pieces of himmd's DDS edge that its services and actions share (internal to
// server/dds): who is on the other end (ParticipantWatch), one service's endpoints
// (ServiceChannel, a wire::rosrpc::Channel whose requests come with their caller), and the
// topics himmd publishes (PublishedTopic).

#include <spdlog/spdlog.h>

#include <fastdds/rtps/common/InstanceHandle.h>
#include <fastdds/rtps/common/WriteParams.h>
#include <fastdds/rtps/reader/ReaderDiscoveryInfo.h>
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
#include "himm/wire/service_channel.h"

namespace himm::server::edge {

namespace dds = eprosima::fastdds::dds;
namespace rtps = eprosima::fastrtps::rtps;
using ReturnCode_t = eprosima::fastrtps::types::ReturnCode_t;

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
    rmw_cyclone_.Discovered(info);
    const rtps::GUID_t& guid = info.info.guid();
    MutexLock lock(mu_);
    if (info.status == rtps::WriterDiscoveryInfo::REMOVED_WRITER) {
      callers_.erase(guid);
    } else {
      callers_[guid] = AuthenticatedCaller(base_, info.info.m_qos.m_partition.getNames());
    }
  }

  // Hears the topic of every remote reader discovered from now on (on discovery's thread:
  // it must not block). Set before the participant exists.
  void set_reader_hook(std::function<void(const std::string& topic)> hook) {
    reader_hook_ = std::move(hook);
  }

  void on_subscriber_discovery(dds::DomainParticipant* /*participant*/,
                               rtps::ReaderDiscoveryInfo&& info) override {
    if (info.status == rtps::ReaderDiscoveryInfo::DISCOVERED_READER && reader_hook_) {
      reader_hook_(info.info.topicName().to_string());
    }
  }

  // Who announced rmw_cyclonedds's layout: their requests carry its header.
  const wire::rosrpc::RmwCycloneWriters& rmw_cyclone() const { return rmw_cyclone_; }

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
  wire::rosrpc::RmwCycloneWriters rmw_cyclone_;
  std::function<void(const std::string&)> reader_hook_;
};

// Type-erased endpoint so the server can hold all of them in one list.
class Endpoint {
 public:
  virtual ~Endpoint() = default;
  virtual void Close() = 0;
};

// What every endpoint of the edge is made with: a service side whose late replies go to
// the workers, and what himmd's handlers need besides.
struct Edge : wire::rosrpc::Side {
  WorkerPool* pool = nullptr;
  const ParticipantWatch* watch = nullptr;
  const std::atomic<bool>* accepting = nullptr;  // false once himmd is shutting down
};

// Where a request came from (wire::rosrpc::Requester) and who sent it, for the handlers
// that authorise by it.
struct Requester : wire::rosrpc::Requester {
  Caller caller;
};

// One of himmd's services: a wire::rosrpc::Channel whose requests come with their caller.
template <typename Request, typename RequestBase, typename Response, typename ResponseBase>
class ServiceChannel {
 public:
  using Channel = wire::rosrpc::Channel<Request, RequestBase, Response, ResponseBase>;
  using Sample = typename Channel::Sample;
  using OnRequest =
      std::function<void(std::shared_ptr<Sample> sample, const Status& decoded, Requester from)>;

  // `name`: the ROS 2 service name below /himm ("recall", "distill_rules/_action/send_goal").
  ServiceChannel(std::string name, const Edge& edge, const wire::CdrLimits& limits,
                 OnRequest on_request)
      : channel_(
            std::move(name), edge, limits,
            [watch = edge.watch, on_request = std::move(on_request)](std::shared_ptr<Sample> sample,
                                                                     const Status& decoded,
                                                                     wire::rosrpc::Requester from) {
              Caller caller = watch->CallerOf(from.request_writer);
              on_request(std::move(sample), decoded, Requester{std::move(from), std::move(caller)});
            }) {}

  const std::string& name() const { return channel_.name(); }
  Status Create() { return channel_.Create(); }
  void Close() { channel_.Close(); }
  void Reply(const Requester& to, std::shared_ptr<const Response> reply) {
    channel_.Reply(to, std::move(reply));
  }

 private:
  Channel channel_;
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
