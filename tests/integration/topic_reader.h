#pragma once

// A plain DDS subscriber, as a dashboard or a ROS 2 node would be: its own participant, the
// generated type of one topic and nothing of libhimm_client. It keeps every sample it takes.

#include <gtest/gtest.h>

#include <chrono>
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <string>
#include <vector>

#include "himm/common/mutex.h"
#include "himm/wire/dds.h"

namespace himm::testing {

template <typename Msg, typename PubSubType>
class TopicReader final : public eprosima::fastdds::dds::DataReaderListener {
 public:
  // Subscribes to `topic` in the test's partition with `qos`.
  TopicReader(const wire::DdsOptions& dds, const std::string& topic,
              const eprosima::fastdds::dds::DataReaderQos& qos) {
    namespace fdds = eprosima::fastdds::dds;
    auto p = wire::CreateParticipant(dds, "himm-test-topic-reader");
    EXPECT_TRUE(p.ok()) << p.status().ToString();
    if (!p.ok()) return;
    participant_ = *p;
    fdds::TypeSupport type(new PubSubType());
    type.register_type(participant_);
    fdds::SubscriberQos sub_qos = fdds::SUBSCRIBER_QOS_DEFAULT;
    if (!dds.partition.empty()) sub_qos.partition().push_back(dds.partition.c_str());
    subscriber_ = participant_->create_subscriber(sub_qos);
    topic_ = participant_->create_topic(topic, type.get_type_name(), fdds::TOPIC_QOS_DEFAULT);
    EXPECT_NE(topic_, nullptr) << topic;
    if (subscriber_ == nullptr || topic_ == nullptr) return;
    reader_ = subscriber_->create_datareader(topic_, qos, this);
    EXPECT_NE(reader_, nullptr);
  }

  ~TopicReader() override {
    if (participant_ == nullptr) return;
    if (reader_ != nullptr) {
      reader_->set_listener(nullptr);
      subscriber_->delete_datareader(reader_);
    }
    wire::DeleteParticipant(participant_);
  }

  void on_data_available(eprosima::fastdds::dds::DataReader* reader) override {
    Msg sample;
    eprosima::fastdds::dds::SampleInfo info;
    while (reader->take_next_sample(&sample, &info) == ReturnCode_t::RETCODE_OK) {
      if (!info.valid_data) continue;
      MutexLock lock(mu_);
      samples_.push_back(sample);
      cv_.NotifyAll();
    }
  }

  // Waits until `n` samples arrived or `timeout_ms` passed; returns those taken so far.
  std::vector<Msg> WaitFor(size_t n, int timeout_ms) {
    MutexLock lock(mu_);
    cv_.WaitFor(lock, std::chrono::milliseconds(timeout_ms),
                [&]() HIMM_REQUIRES(mu_) { return samples_.size() >= n; });
    return samples_;
  }

 private:
  eprosima::fastdds::dds::DomainParticipant* participant_ = nullptr;
  eprosima::fastdds::dds::Subscriber* subscriber_ = nullptr;
  eprosima::fastdds::dds::Topic* topic_ = nullptr;
  eprosima::fastdds::dds::DataReader* reader_ = nullptr;
  Mutex mu_;
  CondVar cv_;
  std::vector<Msg> samples_ HIMM_GUARDED_BY(mu_);
};

}  // namespace himm::testing
