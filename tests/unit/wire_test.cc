#include <gtest/gtest.h>

#include <cmath>

#include "cdr_samples.h"
#include "himm/wire/convert.h"
#include "himm/wire/dds.h"
#include "himm/wire/raw_type.h"
#include "himm/wire/services.h"
#include "test_util.h"

namespace himm::wire {
namespace wire_test {
namespace {

template <typename Svc>
std::vector<uint8_t> Serialize(typename Svc::Response& rep) {
  typename Svc::ResponseType type;
  return himm::testing::EncodeSample(type, rep);
}

TEST(WireTest, ClientIdFilterMatchesOnlyTheNamedClient) {
  GetEpisodeService::Response rep;
  rep.header().client_id("cl-robot-7");
  rep.header().request_id(42);
  rep.episode().instruction("cl-robot-7 is not the header");
  const auto bytes = Serialize<GetEpisodeService>(rep);
  const auto n = static_cast<uint32_t>(bytes.size());
  EXPECT_TRUE(ReplyIsFor(bytes.data(), n, "cl-robot-7"));
  EXPECT_FALSE(ReplyIsFor(bytes.data(), n, "cl-robot-"));
  EXPECT_FALSE(ReplyIsFor(bytes.data(), n, "cl-robot-77"));
  EXPECT_FALSE(ReplyIsFor(bytes.data(), n, ""));
  EXPECT_FALSE(ReplyIsFor(bytes.data(), 10, "cl-robot-7"));  // truncated
  IngestObservationService::Response other;
  other.header().client_id("cl-robot-7");
  const auto b2 = Serialize<IngestObservationService>(other);
  EXPECT_TRUE(ReplyIsFor(b2.data(), static_cast<uint32_t>(b2.size()), "cl-robot-7"));
}

TEST(WireTest, TopicAndTypeNamesFollowRos2) {
  EXPECT_EQ(RequestTopic(BeginEpisodeService::kName), "rq/himm/begin_episodeRequest");
  EXPECT_EQ(ReplyTopic(BeginEpisodeService::kName), "rr/himm/begin_episodeReply");
  BeginEpisodeService::RequestType req;
  BeginEpisodeService::ResponseType rep;
  EXPECT_STREQ(req.getName(), "himm_msgs::srv::dds_::BeginEpisode_Request_");
  EXPECT_STREQ(rep.getName(), "himm_msgs::srv::dds_::BeginEpisode_Response_");
}

// A robot's topics as rmw_fastrtps and rmw_cyclonedds name them on DDS.
TEST(WireTest, RosTopicsAndTypesGetTheirDdsNames) {
  EXPECT_EQ(RosTopicName("/camera/color/image_raw"), "rt/camera/color/image_raw");
  EXPECT_EQ(RosTopicName("tf"), "rt/tf");
  EXPECT_EQ(RosDdsTypeName("sensor_msgs/msg/Image"), "sensor_msgs::msg::dds_::Image_");
  EXPECT_EQ(RosDdsTypeName("tf2_msgs/msg/TFMessage"), "tf2_msgs::msg::dds_::TFMessage_");
  EXPECT_EQ(RosDdsTypeName("not_a_ros_type"), "not_a_ros_type");
  EXPECT_EQ(RosDdsTypeName("pkg/Type"), "pkg/Type");
  EXPECT_EQ(RosDdsTypeName("pkg/msg/"), "pkg/msg/");
}

// Raw samples pass through as bytes; one past the reader's bound is refused, not held.
TEST(WireTest, RawSamplesCarryTheirBytesAndRefuseOversizedOnes) {
  RawSampleType type("sensor_msgs::msg::dds_::Image_", 8);
  EXPECT_STREQ(type.getName(), "sensor_msgs::msg::dds_::Image_");
  std::vector<uint8_t> sent = {0, 1, 0, 0, 7, 7, 7};
  eprosima::fastrtps::rtps::SerializedPayload_t payload(64);
  ASSERT_TRUE(type.serialize(&sent, &payload));
  EXPECT_EQ(type.getSerializedSizeProvider(&sent)(), 7u);
  std::vector<uint8_t> got;
  ASSERT_TRUE(type.deserialize(&payload, &got));
  EXPECT_EQ(got, sent);
  std::vector<uint8_t> big(9, 1);
  ASSERT_TRUE(type.serialize(&big, &payload));
  EXPECT_FALSE(type.deserialize(&payload, &got));
  eprosima::fastrtps::rtps::SerializedPayload_t small(4);
  EXPECT_FALSE(type.serialize(&sent, &small)) << "no room: refused, not overrun";
}

TEST(WireTest, ObservationSurvivesTheWire) {
  auto o = testing::SampleObservation("ep-1", 4);
  o.global_embedding = {"clip", {1, 2, 3}};
  himm_msgs::msg::Observation w;
  ToWire(o, &w);
  auto back = FromWire(w);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->pose.orientation.coeffs(), o.pose.orientation.coeffs());
  EXPECT_EQ(back->rgb.data, o.rgb.data);
  EXPECT_EQ(back->rgb.encoding, ImageEncoding::kJpeg);
  EXPECT_EQ(back->regions[0].box_3d->min, o.regions[0].box_3d->min);
  EXPECT_EQ(back->global_embedding.values, o.global_embedding.values);
  EXPECT_EQ(back->cognitive_state, o.cognitive_state);
  w.rgb().encoding("bmp");
  EXPECT_EQ(FromWire(w).status().code(), Code::kInvalidArgument);
}

TEST(WireTest, StatusCodesCrossTheWireUnchanged) {
  himm_msgs::msg::ReplyStatus w;
  ToWire(Status::FailedPrecondition("episode ended"), &w);
  EXPECT_EQ(w.code(), 9);
  const Status back = FromWire(w);
  EXPECT_EQ(back.code(), Code::kFailedPrecondition);
  EXPECT_EQ(back.message(), "episode ended");
}

}  // namespace
}  // namespace wire_test
}  // namespace himm::wire

#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>
#include <fastrtps/xmlparser/XMLProfileManager.h>

#include <fastdds/dds/domain/DomainParticipantFactory.hpp>

namespace himm::wire {
namespace wire_test {
namespace {

// A data_writer profile of the loaded XML files, as Fast DDS 2.9 keeps it.
struct WriterProfile {
  bool ok = false;
  eprosima::fastrtps::PublisherAttributes atts;
};
WriterProfile LoadWriterProfile(const std::string& name) {
  WriterProfile p;
  p.ok = eprosima::fastrtps::xmlparser::XMLProfileManager::fillPublisherAttributes(name, p.atts) ==
         eprosima::fastrtps::xmlparser::XMLP_ret::XML_OK;
  return p;
}

TEST(WireTest, ShippedFastDdsProfileLoads) {
  auto* factory = eprosima::fastdds::dds::DomainParticipantFactory::get_instance();
  const std::string path = std::string(HIMM_SOURCE_DIR) + "/deploy/fastdds-profiles.xml";
  EXPECT_EQ(factory->load_XML_profiles_file(path), ReturnCode_t::RETCODE_OK) << path;
  eprosima::fastdds::dds::DomainParticipantQos qos;
  EXPECT_EQ(factory->get_participant_qos_from_profile("himm_participant", qos),
            ReturnCode_t::RETCODE_OK);
  // UDPv4 only, as himmd by default: no shared memory (docs/robustness.md).
  ASSERT_EQ(qos.transport().user_transports.size(), 1u);
  EXPECT_NE(std::dynamic_pointer_cast<eprosima::fastdds::rtps::UDPv4TransportDescriptor>(
                qos.transport().user_transports[0]),
            nullptr);
  EXPECT_FALSE(qos.transport().use_builtin_transports);
  // Writers: himm's 100 ms heartbeat (dds.heartbeat_period_ms), synchronous.
  const WriterProfile writer = LoadWriterProfile("himm_writer");
  ASSERT_TRUE(writer.ok);
  EXPECT_EQ(writer.atts.times.heartbeatPeriod, eprosima::fastrtps::Duration_t(0, 100000000u));
  EXPECT_EQ(writer.atts.qos.m_publishMode.kind, eprosima::fastdds::dds::SYNCHRONOUS_PUBLISH_MODE);
}

TEST(WireTest, LinkTuningOutOfRangeIsRefusedWithTheSettingNamed) {
  struct Case {
    const char* setting;
    void (*set)(DdsOptions&);
  };
  const Case cases[] = {
      {"dds.udp_max_message_bytes", [](DdsOptions& o) { o.udp_max_message_bytes = 999; }},
      {"dds.udp_max_message_bytes", [](DdsOptions& o) { o.udp_max_message_bytes = 65501; }},
      {"dds.max_bytes_per_second", [](DdsOptions& o) { o.max_bytes_per_second = 1ull << 40; }},
      {"dds.heartbeat_period_ms", [](DdsOptions& o) { o.heartbeat_period_ms = 0; }},
      {"dds.heartbeat_period_ms", [](DdsOptions& o) { o.heartbeat_period_ms = 60001; }},
      {"dds.reply_wait_ms", [](DdsOptions& o) { o.reply_wait_ms = 60001; }},
  };
  for (const Case& c : cases) {
    DdsOptions o;
    o.security = {};
    c.set(o);
    auto p = CreateParticipant(o, "himm-test");
    ASSERT_FALSE(p.ok()) << c.setting;
    EXPECT_EQ(p.status().code(), Code::kInvalidArgument);
    EXPECT_NE(p.status().message().find(c.setting), std::string::npos) << p.status().message();
  }
}

// The DDS Security handshake is not fragmented: small datagrams under security are refused
// before Fast DDS gets to fail every authentication (TestbedTest measured 4000 failing).
TEST(WireTest, SmallDatagramsUnderSecurityAreRefusedWithTheReason) {
  DdsOptions o;
  o.security = {true, "/nonexistent-keystore", "/himm/robots/r1", "Enforce"};
  o.udp_max_message_bytes = 1400;
  auto p = CreateParticipant(o, "himm-test");
  ASSERT_FALSE(p.ok());
  EXPECT_EQ(p.status().code(), Code::kInvalidArgument);
  EXPECT_NE(p.status().message().find("handshake"), std::string::npos) << p.status().message();
}

TEST(WireTest, ServiceWritersFollowTheLinkTuning) {
  DdsOptions o;
  const auto plain = ServiceWriterQos(o);
  EXPECT_EQ(plain.publish_mode().kind, eprosima::fastdds::dds::SYNCHRONOUS_PUBLISH_MODE);
  EXPECT_EQ(plain.reliable_writer_qos().times.heartbeatPeriod,
            eprosima::fastrtps::Duration_t(0, 100000000u));
  o.max_bytes_per_second = 1'000'000;
  o.heartbeat_period_ms = 2500;
  const auto paced = ServiceWriterQos(o);
  EXPECT_EQ(paced.publish_mode().kind, eprosima::fastdds::dds::ASYNCHRONOUS_PUBLISH_MODE);
  EXPECT_STRNE(paced.publish_mode().flow_controller_name, "");
  EXPECT_EQ(paced.reliable_writer_qos().times.heartbeatPeriod,
            eprosima::fastrtps::Duration_t(2, 500000000u));
}

// Fast DDS 2.9 does not count the filter information of writer-side filtered readers in a
// fragment (docs/robustness.md): replies leave through a flow controller whose budget per
// period is a message less room for it, at the link's pace when there is one.
TEST(WireTest, RepliesGoThroughAFlowControllerThatLeavesRoomInEveryFragment) {
  struct Case {
    uint32_t datagram;
    uint64_t bytes_per_second;
    uint64_t period_ms;
    int32_t budget;
  };
  // Without a limit one budget a millisecond; a slow link in 10 ms slices; a fast one in
  // shorter slices of at most the budget; past 57 MB/s the budget itself is the limit.
  for (const Case& c : {Case{65500, 0, 1, 65500 - 8192}, Case{1400, 0, 1, 1400 - 350},
                        Case{65500, 1'000'000, 10, 10'000}, Case{65500, 10'000'000, 5, 50'000},
                        Case{65500, 100'000'000, 1, 65500 - 8192}}) {
    SCOPED_TRACE(std::to_string(c.datagram) + " " + std::to_string(c.bytes_per_second));
    DdsOptions o;
    o.security = {};
    o.udp_max_message_bytes = c.datagram;
    o.max_bytes_per_second = c.bytes_per_second;
    const auto reply = ReplyWriterQos(o);
    EXPECT_EQ(reply.publish_mode().kind, eprosima::fastdds::dds::ASYNCHRONOUS_PUBLISH_MODE);
    auto p = CreateParticipant(o, "himm-test");
    ASSERT_TRUE(p.ok()) << p.status().ToString();
    const auto& flows = (*p)->get_qos().flow_controllers();
    ASSERT_EQ(flows.size(), 1u);
    EXPECT_STREQ(flows[0]->name, reply.publish_mode().flow_controller_name);
    EXPECT_EQ(flows[0]->period_ms, c.period_ms);
    EXPECT_EQ(flows[0]->max_bytes_per_period, c.budget);
    (*p)->delete_contained_entities();
    eprosima::fastdds::dds::DomainParticipantFactory::get_instance()->delete_participant(*p);
  }
  // Requests are not filtered: a client's writers stay synchronous without a link limit.
  EXPECT_EQ(ServiceWriterQos(DdsOptions{}).publish_mode().kind,
            eprosima::fastdds::dds::SYNCHRONOUS_PUBLISH_MODE);
}

TEST(WireTest, ShippedLossyLinkProfileMatchesTheLossyLinkOptions) {
  auto* factory = eprosima::fastdds::dds::DomainParticipantFactory::get_instance();
  const std::string path = std::string(HIMM_SOURCE_DIR) + "/deploy/fastdds-profiles.xml";
  ASSERT_EQ(factory->load_XML_profiles_file(path), ReturnCode_t::RETCODE_OK) << path;
  eprosima::fastdds::dds::DomainParticipantQos qos;
  ASSERT_EQ(factory->get_participant_qos_from_profile("himm_participant_lossy_link", qos),
            ReturnCode_t::RETCODE_OK);
  // dds.udp_max_message_bytes: 1400 and dds.max_bytes_per_second: 1000000 (10 ms slices).
  ASSERT_EQ(qos.transport().user_transports.size(), 1u);
  auto udp = std::dynamic_pointer_cast<eprosima::fastdds::rtps::UDPv4TransportDescriptor>(
      qos.transport().user_transports[0]);
  ASSERT_NE(udp, nullptr);
  EXPECT_EQ(udp->maxMessageSize, 1400u);
  EXPECT_EQ(qos.wire_protocol().throughput_controller.bytesPerPeriod, 10000u);
  EXPECT_EQ(qos.wire_protocol().throughput_controller.periodMillisecs, 10u);
  const WriterProfile writer = LoadWriterProfile("himm_writer_lossy_link");
  ASSERT_TRUE(writer.ok);
  EXPECT_EQ(writer.atts.times.heartbeatPeriod, eprosima::fastrtps::Duration_t(0, 100000000u));
  EXPECT_EQ(writer.atts.qos.m_publishMode.kind, eprosima::fastdds::dds::ASYNCHRONOUS_PUBLISH_MODE);
}

}  // namespace
}  // namespace wire_test
}  // namespace himm::wire
