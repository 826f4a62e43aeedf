#pragma once

// A ROS 2 client of a std_srvs/srv/Trigger service as rmw_fastrtps_cpp lays it out (what
// `ros2 service call NAME std_srvs/srv/Trigger` sends on Fast DDS): the request writer on
// rq<NAME>Request, the reply reader on rr<NAME>Reply, the request written with the reply
// reader's GUID as its related sample identity, and a reply taken as the call's when its
// related identity is (that reader's GUID, the request's sequence number).

#include <gtest/gtest.h>

#include <fastdds/rtps/common/WriteParams.h>
#include <chrono>
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <optional>
#include <string>
#include <thread>

#include "himm/wire/dds.h"
#include "ros2/std_srvsPubSubTypes.h"

namespace himm::testing {

class TriggerClient {
 public:
  // `dds`: the robot's domain (ROS 2 topics have no partition); `service`: its full name.
  TriggerClient(const wire::DdsOptions& dds, const std::string& service) {
    namespace fdds = eprosima::fastdds::dds;
    auto p = wire::CreateParticipant(dds, "himm-test-trigger-client");
    EXPECT_TRUE(p.ok()) << p.status().ToString();
    if (!p.ok()) return;
    participant_ = *p;
    fdds::TypeSupport req(new std_srvs::srv::Trigger_RequestPubSubType());
    fdds::TypeSupport rep(new std_srvs::srv::Trigger_ResponsePubSubType());
    req.register_type(participant_);
    rep.register_type(participant_);
    fdds::Topic* rq = participant_->create_topic(wire::RosRequestTopic(service),
                                                 req.get_type_name(), fdds::TOPIC_QOS_DEFAULT);
    fdds::Topic* rr = participant_->create_topic(wire::RosReplyTopic(service), rep.get_type_name(),
                                                 fdds::TOPIC_QOS_DEFAULT);
    fdds::Publisher* pub = participant_->create_publisher(fdds::PUBLISHER_QOS_DEFAULT);
    fdds::Subscriber* sub = participant_->create_subscriber(fdds::SUBSCRIBER_QOS_DEFAULT);
    if (rq == nullptr || rr == nullptr || pub == nullptr || sub == nullptr) {
      ADD_FAILURE() << "DDS refused the client's entities of " << service;
      return;
    }
    writer_ = pub->create_datawriter(rq, wire::ServiceWriterQos(dds));
    reader_ = sub->create_datareader(rr, wire::ServiceReaderQos());
    EXPECT_NE(writer_, nullptr);
    EXPECT_NE(reader_, nullptr);
  }

  ~TriggerClient() {
    if (participant_ != nullptr) wire::DeleteParticipant(participant_);
  }

  // Calls the service once both endpoints matched the server's (as a ROS 2 client waits for
  // the service); nullopt when it did not answer within `timeout_ms`.
  std::optional<std_srvs::srv::Trigger_Response> Call(int timeout_ms = 20000) {
    namespace fdds = eprosima::fastdds::dds;
    namespace rtps = eprosima::fastrtps::rtps;
    if (writer_ == nullptr || reader_ == nullptr) return std::nullopt;
    const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
    fdds::PublicationMatchedStatus pub;
    fdds::SubscriptionMatchedStatus sub;
    while (std::chrono::steady_clock::now() < until &&
           (writer_->get_publication_matched_status(pub) != ReturnCode_t::RETCODE_OK ||
            reader_->get_subscription_matched_status(sub) != ReturnCode_t::RETCODE_OK ||
            pub.current_count == 0 || sub.current_count == 0)) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    std_srvs::srv::Trigger_Request request;
    rtps::WriteParams params;
    params.related_sample_identity().writer_guid(reader_->guid());
    if (!writer_->write(&request, params)) return std::nullopt;
    const rtps::SampleIdentity sent = params.sample_identity();
    while (std::chrono::steady_clock::now() < until) {
      std_srvs::srv::Trigger_Response reply;
      fdds::SampleInfo info;
      while (reader_->take_next_sample(&reply, &info) == ReturnCode_t::RETCODE_OK) {
        if (info.valid_data && info.related_sample_identity.writer_guid() == reader_->guid() &&
            info.related_sample_identity.sequence_number() == sent.sequence_number()) {
          return reply;
        }
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return std::nullopt;
  }

 private:
  using ReturnCode_t = eprosima::fastrtps::types::ReturnCode_t;
  eprosima::fastdds::dds::DomainParticipant* participant_ = nullptr;
  eprosima::fastdds::dds::DataWriter* writer_ = nullptr;
  eprosima::fastdds::dds::DataReader* reader_ = nullptr;
};

}  // namespace himm::testing
