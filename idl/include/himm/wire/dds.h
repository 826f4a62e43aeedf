#pragma once

// Everything both ends of the himm protocol need from Fast DDS: participant set-up from
// options, the QoS of service endpoints, the client-id content filter, ROS 2 topic naming.
// Internal to the edge; public headers use himm/wire/dds_options.h.

#include <fastdds/rtps/participant/ParticipantDiscoveryInfo.h>
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantListener.hpp>
#include <fastdds/dds/publisher/qos/DataWriterQos.hpp>
#include <fastdds/dds/publisher/qos/PublisherQos.hpp>
#include <fastdds/dds/subscriber/qos/DataReaderQos.hpp>
#include <fastdds/dds/subscriber/qos/SubscriberQos.hpp>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "himm/common/mutex.h"
#include "himm/common/status.h"
#include "himm/wire/dds_options.h"

namespace himm::wire {

// What a himmd announces of itself in discovery (participant properties that Fast DDS
// propagates in its participant announcements): so that a second himmd on the same domain
// and partition, and clients that see two, can name it.
struct ServerAnnouncement {
  std::string host;
  int64_t pid = 0;
  std::string database;
  std::string partition;
  int64_t started_ns = 0;

  // "host H pid N database DB"
  std::string Describe() const;
  bool operator==(const ServerAnnouncement&) const = default;
};

// Creates a participant with explicit transports (SHM and UDPv4 sized per the options) and
// registers the client-id filter factory. UNAVAILABLE when Fast DDS refuses.
// `listener`, when given, hears the participant's events from its first discovery on (no
// status callbacks: StatusMask none). `announce` (himmd's) goes into the participant's
// announcements.
Result<eprosima::fastdds::dds::DomainParticipant*> CreateParticipant(
    const DdsOptions& options, const std::string& name,
    eprosima::fastdds::dds::DomainParticipantListener* listener = nullptr,
    const ServerAnnouncement* announce = nullptr);

// Keeps the himmd announcements a participant discovered (and drops those that left):
// DomainParticipantListener::on_participant_discovery calls Discovered. Thread-safe.
class ServerDirectory {
 public:
  // Records or forgets the participant `info` describes; true when it is a himmd that was
  // not known before. A himmd of the same host and database replaces an older one (the same
  // server restarted: a database has one himmd at a time).
  bool Discovered(const eprosima::fastrtps::rtps::ParticipantDiscoveryInfo& info);
  // The himmd known now whose partition is `partition`, by participant.
  std::vector<ServerAnnouncement> InPartition(const std::string& partition) const;

 private:
  mutable Mutex mu_;
  std::map<eprosima::fastrtps::rtps::GuidPrefix_t, ServerAnnouncement> servers_
      HIMM_GUARDED_BY(mu_);
};
// True when the participant runs DDS Security (false also when a Permissive strategy fell
// back to running without it).
bool UsesSecurity(const eprosima::fastdds::dds::DomainParticipant* participant);
// Puts publisher and subscriber QoS in `partitions` (none: the default partition).
void SetPartitions(const std::vector<std::string>& partitions,
                   eprosima::fastdds::dds::PublisherQos& publisher,
                   eprosima::fastdds::dds::SubscriberQos& subscriber);
// Deletes the participant and every entity it holds.
void DeleteParticipant(eprosima::fastdds::dds::DomainParticipant* participant);

// Service endpoints: RELIABLE, VOLATILE, KEEP_LAST(depth) like ROS 2's services_default,
// but 64 deep instead of 10, so that a client's ingest window (up to 64 requests in flight)
// never overwrites a request that is not yet acknowledged; writers filter on the writer side
// for up to 256 filtered readers. History depth does not take part in QoS matching, so ROS 2
// clients with depth 10 match.
inline constexpr int kServiceHistoryDepth = 64;
// The writer follows the options' link tuning: heartbeat period, and the participant's flow
// controller when max_bytes_per_second is set (CreateParticipant registers it).
eprosima::fastdds::dds::DataWriterQos ServiceWriterQos(const DdsOptions& options,
                                                       int depth = kServiceHistoryDepth);
// A server's reply (and action feedback) writers: ServiceWriterQos, published through a flow
// controller whose budget leaves each fragment room for the filter information Fast DDS 2.9
// adds for writer-side filtered readers without counting it (docs/robustness.md, "Large
// replies to several filtered clients"): the link's when max_bytes_per_second is set, else
// one that paces a message less that room each millisecond.
eprosima::fastdds::dds::DataWriterQos ReplyWriterQos(const DdsOptions& options,
                                                     int depth = kServiceHistoryDepth);
eprosima::fastdds::dds::DataReaderQos ServiceReaderQos(int depth = kServiceHistoryDepth);

// Published topics (docs/protocol.md, "Change events" and "Diagnostics"): RELIABLE,
// TRANSIENT_LOCAL and KEEP_LAST `depth` on both ends, so a reader that joins late gets the
// last `depth` samples; the writer follows the link tuning as ServiceWriterQos does.
inline constexpr int kEventHistoryDepth = 256;
inline constexpr const char* kEventTopic = "rt/himm/events";  // ROS 2 topic /himm/events
eprosima::fastdds::dds::DataWriterQos TopicWriterQos(const DdsOptions& options, int depth);
eprosima::fastdds::dds::DataReaderQos TopicReaderQos(int depth);

// ROS 2 names: himmd's service "begin_episode" -> "rq/himm/begin_episodeRequest" and
// "rr/himm/begin_episodeReply"; any service by its full name, "/himm_recorder/end_episode"
// -> "rq/himm_recorder/end_episodeRequest" and "rr/himm_recorder/end_episodeReply".
std::string RequestTopic(std::string_view service);
std::string ReplyTopic(std::string_view service);
std::string RosRequestTopic(std::string_view ros_service);
std::string RosReplyTopic(std::string_view ros_service);

// The custom content filter that keeps only replies whose header.client_id equals the
// expression parameter. It reads the first CDR string of the serialized reply, so it needs no
// TypeObject; every reply type starts with ReplyHeader { string client_id; ... }.
inline constexpr const char* kClientIdFilterClass = "HIMM_CLIENT_ID";
// The filter's test: true when the serialized reply (with its 4-byte encapsulation header)
// starts with the CDR string `client_id`.
bool ReplyIsFor(const uint8_t* payload, uint32_t length, std::string_view client_id);
inline constexpr const char* kClientIdFilterExpression = "header.client_id = %0";

}  // namespace himm::wire
