#pragma once

// A DDS peer that sends arbitrary bytes as the requests of one himm service, as a hostile
// or broken client would, and reads the replies with the generated types.

#include <fastdds/rtps/common/SerializedPayload.h>
#include <gtest/gtest.h>

#include <chrono>
#include <condition_variable>
#include <cstring>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TopicDataType.hpp>
#include <mutex>
#include <optional>
#include <thread>
#include <vector>

#include "cdr_samples.h"
#include "himm/common/status.h"
#include "himm/wire/dds.h"
#include "himm/wire/raw_type.h"

namespace himm::testing {

// A peer's two endpoints of one service: a writer of raw bytes under the request type's
// name and a reader of the replies with the generated reply type `ReplyType`.
template <typename ReplyType>
class RawEndpoints {
 public:
  RawEndpoints(const wire::DdsOptions& dds, const std::string& service,
               const std::string& request_type) {
    namespace fdds = eprosima::fastdds::dds;
    auto p = wire::CreateParticipant(dds, "himm-raw-requester");
    EXPECT_TRUE(p.ok()) << p.status().ToString();
    if (!p.ok()) return;
    participant_ = *p;
    fdds::TypeSupport req(new wire::RawSampleType(request_type, UINT32_MAX));
    fdds::TypeSupport rep(new ReplyType());
    req.register_type(participant_);
    rep.register_type(participant_);
    fdds::PublisherQos pub_qos = fdds::PUBLISHER_QOS_DEFAULT;
    fdds::SubscriberQos sub_qos = fdds::SUBSCRIBER_QOS_DEFAULT;
    pub_qos.partition().push_back(dds.partition.c_str());
    sub_qos.partition().push_back(dds.partition.c_str());
    auto* pub = participant_->create_publisher(pub_qos);
    auto* sub = participant_->create_subscriber(sub_qos);
    auto* req_topic = participant_->create_topic(wire::RequestTopic(service), req.get_type_name(),
                                                 fdds::TOPIC_QOS_DEFAULT);
    auto* rep_topic = participant_->create_topic(wire::ReplyTopic(service), rep.get_type_name(),
                                                 fdds::TOPIC_QOS_DEFAULT);
    writer_ = pub->create_datawriter(req_topic, wire::ServiceWriterQos(dds));
    reader_ = sub->create_datareader(rep_topic, wire::ServiceReaderQos());
    EXPECT_NE(writer_, nullptr);
    EXPECT_NE(reader_, nullptr);
  }
  ~RawEndpoints() { wire::DeleteParticipant(participant_); }

  // Waits until himmd's request reader and reply writer are matched.
  bool WaitMatched(int timeout_ms = 10000) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
    while (std::chrono::steady_clock::now() < until) {
      eprosima::fastdds::dds::PublicationMatchedStatus pub;
      eprosima::fastdds::dds::SubscriptionMatchedStatus sub;
      writer_->get_publication_matched_status(pub);
      reader_->get_subscription_matched_status(sub);
      if (pub.current_count > 0 && sub.current_count > 0) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return false;
  }

  void Send(std::vector<uint8_t> bytes) { ASSERT_TRUE(writer_->write(&bytes)); }

 protected:
  using ReturnCode_t = eprosima::fastrtps::types::ReturnCode_t;
  eprosima::fastdds::dds::DomainParticipant* participant_ = nullptr;
  eprosima::fastdds::dds::DataWriter* writer_ = nullptr;
  eprosima::fastdds::dds::DataReader* reader_ = nullptr;
};

template <typename Svc>
class RawRequester : public RawEndpoints<typename Svc::ResponseType> {
 public:
  explicit RawRequester(const wire::DdsOptions& dds)
      : RawEndpoints<typename Svc::ResponseType>(dds, std::string(Svc::kName),
                                                 typename Svc::RequestType().getName()) {}
  using RawEndpoints<typename Svc::ResponseType>::Send;

  // Sends `bytes` and waits for the reply to (client_id, request_id), sending again each
  // second: a reader matched on this side may not be matched yet on himmd's, and replies
  // written before that never arrive (VOLATILE). nullopt when no reply came.
  std::optional<Status> Call(const std::vector<uint8_t>& bytes, const std::string& client_id,
                             uint64_t request_id, int attempts = 5, int attempt_ms = 1000) {
    for (int i = 0; i < attempts; ++i) {
      Send(bytes);
      if (auto reply = WaitReply(client_id, request_id, attempt_ms)) return reply;
    }
    return std::nullopt;
  }

  // The status of the reply to (client_id, request_id), or nullopt when none came in time.
  std::optional<Status> WaitReply(const std::string& client_id, uint64_t request_id,
                                  int timeout_ms = 5000) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
    while (std::chrono::steady_clock::now() < until) {
      typename Svc::Response rep;
      eprosima::fastdds::dds::SampleInfo info;
      while (this->reader_->take_next_sample(&rep, &info) ==
             eprosima::fastrtps::types::ReturnCode_t::RETCODE_OK) {
        if (info.valid_data && rep.header().client_id() == client_id &&
            rep.header().request_id() == request_id) {
          return Status(static_cast<Code>(rep.status().code()), rep.status().message());
        }
      }
      this->reader_->wait_for_unread_message(eprosima::fastrtps::Duration_t(0, 50'000'000));
    }
    return std::nullopt;
  }
};

// The serialized bytes of a generated request, as its own type support writes them.
template <typename Svc>
std::vector<uint8_t> Encode(typename Svc::Request& req) {
  typename Svc::RequestType type;
  return EncodeSample(type, req);
}

// Arbitrary bytes as the requests of one service of an action ("distill_rules/_action/
// send_goal"), and its replies read with the generated `ResponseType`: an action's samples
// carry no himm header, so every reply on the topic is taken as this requester's (a test's
// partition holds no other requester).
template <typename RequestType, typename ResponseType, typename Response>
class RawActionRequester : public RawEndpoints<ResponseType> {
 public:
  RawActionRequester(const wire::DdsOptions& dds, const std::string& service)
      : RawEndpoints<ResponseType>(dds, service, RequestType().getName()) {}
  using RawEndpoints<ResponseType>::Send;

  // Sends `bytes` until a reply comes (each second, as RawRequester::Call does); the replies
  // taken, empty when none came.
  std::vector<Response> Call(const std::vector<uint8_t>& bytes, int attempts = 5) {
    for (int i = 0; i < attempts; ++i) {
      Send(bytes);
      auto got = Take(1000);
      if (!got.empty()) return got;
    }
    return {};
  }

  // Every reply that arrives within `timeout_ms` of the first (or of the call, when none).
  std::vector<Response> Take(int timeout_ms) {
    std::vector<Response> out;
    const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
    while (std::chrono::steady_clock::now() < until) {
      Response rep;
      eprosima::fastdds::dds::SampleInfo info;
      while (this->reader_->take_next_sample(&rep, &info) ==
             eprosima::fastrtps::types::ReturnCode_t::RETCODE_OK) {
        if (info.valid_data) out.push_back(rep);
      }
      if (!out.empty()) return out;
      this->reader_->wait_for_unread_message(eprosima::fastrtps::Duration_t(0, 50'000'000));
    }
    return out;
  }
};

}  // namespace himm::testing
