// Robots on other stacks against a real himmd, as fresh processes: himm-cyclone-client (a
// plain Cyclone DDS C program on types idlc generated from the project's IDL, and with
// --rmw cyclonedds the sample layout of rmw_cyclonedds_cpp), himm-cyclone-action-client (a
// ROS 2 action client on rmw_cyclonedds_cpp's layout) and himm-rmw-fastrtps-client
// (rmw_fastrtps_cpp's correlation on Fast DDS). The plain client's first
// call after discovery must be answered at once, with no resend — himmd heartbeats a new
// requester's reply reader before its first reply and holds a reply until that reader is
// matched (docs/protocol.md, "Any DDS client: the first call") — and every answer must be
// what himmctl gets from the same store.

#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include <fastdds/rtps/common/WriteParams.h>
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <thread>

#include "../integration/harness.h"
#include "../unit/test_util.h"
#include "himm/wire/services.h"

namespace himm::testing {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;

class CycloneClientTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dds_ = IsolatedDds();
    server_ = std::make_unique<Himmd>(tmp_.file("himm.db"), dds_);
    server_->Start();
    const fs::path shipped = fs::path(HIMM_SOURCE_DIR) / "tests/data";
    for (const char* name : {"room-train-0001", "room-live-0002"}) {
      const auto r = Himmctl(dds_, {"ingest", (shipped / name).string(), "--no-progress"});
      ASSERT_EQ(r.exit_code, 0) << r.err;
    }
  }

  void TearDown() override {
    if (HasFailure()) std::cerr << "---- himmd log\n" << server_->Log() << "\n";
  }

  // The client program's arguments for the test's himmd and the replayed step.
  std::vector<std::string> ClientArgs(const std::vector<std::string>& extra) const {
    std::vector<std::string> args = {"--domain",    std::to_string(dds_.domain),
                                     "--partition", dds_.partition,
                                     "--interface", "127.0.0.1",
                                     "--peer",      "127.0.0.1",
                                     "--episode",   "room-live-0002",
                                     "--step",      "2"};
    args.insert(args.end(), extra.begin(), extra.end());
    return args;
  }

  // One fresh client process; its JSON, or null with the failure recorded.
  static json Parse(const ProcessResult& r) {
    EXPECT_EQ(r.exit_code, 0) << r.out << "\n" << r.err;
    const json j = json::parse(r.out, nullptr, /*allow_exceptions=*/false);
    EXPECT_FALSE(j.is_discarded()) << r.out;
    return j.is_discarded() ? json() : j;
  }
  json Cyclone(const std::vector<std::string>& extra) {
    return Parse(himm::Run(HIMM_CYCLONE_CLIENT_BIN, ClientArgs(extra)));
  }
  // The action client's arguments for the test's himmd.
  std::vector<std::string> ActionArgs(const std::vector<std::string>& extra) const {
    std::vector<std::string> args = {"--domain",    std::to_string(dds_.domain),
                                     "--partition", dds_.partition,
                                     "--interface", "127.0.0.1",
                                     "--peer",      "127.0.0.1"};
    args.insert(args.end(), extra.begin(), extra.end());
    return args;
  }
  json RmwFastrtps() { return Parse(himm::Run(HIMM_RMW_FASTRTPS_CLIENT_BIN, ClientArgs({}))); }

  // A client's recall equals himmctl's for the same step.
  void ExpectRecallAsHimmctl(const json& got) {
    const json recall = Ctl({"recall", "--episode", "room-live-0002", "--step", "2"});
    EXPECT_EQ(got["selected_episode_id"], recall["selected_episode_id"]);
    EXPECT_EQ(got["selected_episode_id"], "room-train-0001");
    EXPECT_EQ(got["explore"], recall["explore"]);
    EXPECT_EQ(got["evidence"], recall["evidence"].size());
    ASSERT_EQ(got["candidates"].size(), recall["candidates"].size());
    ASSERT_FALSE(recall["candidates"].empty());
    for (size_t i = 0; i < recall["candidates"].size(); ++i) {
      const json& a = got["candidates"][i];
      const json& b = recall["candidates"][i];
      EXPECT_EQ(a["episode_id"], b["episode_id"]) << i;
      EXPECT_EQ(a["step"], b["step"]) << i;
      EXPECT_EQ(a["verified"], b["verified"]) << i;
      EXPECT_NEAR(a["similarity"].get<double>(), b["similarity"].get<double>(), 1e-5) << i;
    }
  }

  json Ctl(const std::vector<std::string>& args) {
    std::vector<std::string> all = {"--json"};
    all.insert(all.end(), args.begin(), args.end());
    const auto r = Himmctl(dds_, all);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return json::parse(r.out, nullptr, false);
  }

  TempDir tmp_;
  wire::DdsOptions dds_;
  std::unique_ptr<Himmd> server_;
};

// 20 fresh clients, each sending its first request once (no resend): every one is answered
// within a second of discovery. Without the heartbeat before a first reply none was.
TEST_F(CycloneClientTest, FirstCallAfterDiscoveryIsAnsweredInTwentyOfTwentyFreshRuns) {
  constexpr int kRuns = 20;
  int answered = 0;
  double worst_ms = 0;
  for (int run = 0; run < kRuns; ++run) {
    const json j = Cyclone({"--resend-ms", "0", "--deadline-ms", "5000"});
    if (j.is_null()) continue;
    const json& first = j["server_status_call"];
    EXPECT_EQ(first["code"], 0) << "run " << run << ": " << first.dump();
    EXPECT_EQ(first["attempts"], 1) << "run " << run;
    const double ms = first["ms"].get<double>();
    EXPECT_LT(ms, 1000.0) << "run " << run << ": the first call took " << ms << " ms";
    if (first["code"] == 0 && ms < 1000.0) ++answered;
    worst_ms = std::max(worst_ms, ms);
    for (const char* call : {"list_episodes_call", "get_episode_call", "recall_call"}) {
      EXPECT_EQ(j[call]["code"], 0) << "run " << run << ": " << j[call].dump();
    }
  }
  EXPECT_EQ(answered, kRuns);
  std::cout << "first calls answered within 1 s: " << answered << "/" << kRuns << ", slowest "
            << worst_ms << " ms\n";
}

// What the Cyclone client gets is what himmctl (libhimm_client on Fast DDS) gets: the server
// status, the episode list, one episode, and recall replayed for a stored step.
TEST_F(CycloneClientTest, AnswersMatchHimmctl) {
  const json c = Cyclone({});
  ASSERT_FALSE(c.is_null());

  const json status = Ctl({"status"});
  EXPECT_EQ(c["server_status"]["version"], status["version"]);
  EXPECT_EQ(c["server_status"]["episodes"], status["episodes"]);
  EXPECT_EQ(c["server_status"]["observations"], status["observations"]);
  EXPECT_EQ(c["server_status"]["schema_version"], status["schema_version"]);
  EXPECT_EQ(c["server_status"]["episodes"], 2);

  const json list = Ctl({"episodes", "list"});
  ASSERT_EQ(c["episodes"].size(), list.size());
  ASSERT_EQ(list.size(), 2u);
  for (size_t i = 0; i < list.size(); ++i) {
    EXPECT_EQ(c["episodes"][i]["episode_id"], list[i]["episode_id"]);
    EXPECT_EQ(c["episodes"][i]["environment_id"], list[i]["environment_id"]);
    EXPECT_EQ(c["episodes"][i]["observation_count"], list[i]["observation_count"]);
  }

  const json episode = Ctl({"episodes", "show", "room-live-0002"});
  EXPECT_EQ(c["episode"]["episode_id"], "room-live-0002");
  EXPECT_EQ(c["episode"]["robot_id"], episode["robot_id"]);
  EXPECT_EQ(c["episode"]["instruction"], episode["instruction"]);
  EXPECT_EQ(c["episode"]["start_ns"], episode["start_ns"]);
  EXPECT_EQ(c["episode"]["trajectory_points"], episode["ground_truth"]["trajectory"].size());

  ExpectRecallAsHimmctl(c["recall"]);
}

// A ROS 2 node on rmw_cyclonedds_cpp: each sample carries its {guid, seq} header before the
// message and its endpoints announce clientid=; himmd takes the header off, answers, and
// puts it back in front of the reply, which the client takes by guid and seq alone.
TEST_F(CycloneClientTest, ANodeOnRmwCycloneddsGetsItsRecall) {
  for (int run = 0; run < 3; ++run) {
    const json c = Cyclone({"--rmw", "cyclonedds", "--resend-ms", "0"});
    ASSERT_FALSE(c.is_null());
    for (const char* call :
         {"server_status_call", "list_episodes_call", "get_episode_call", "recall_call"}) {
      EXPECT_EQ(c[call]["code"], 0) << "run " << run << ": " << c[call].dump();
      EXPECT_EQ(c[call]["attempts"], 1) << "run " << run << ": " << call;
    }
    EXPECT_EQ(c["server_status"]["episodes"], 2);
    EXPECT_EQ(c["episode"]["episode_id"], "room-live-0002");
    ExpectRecallAsHimmctl(c["recall"]);
  }
}

// A ROS 2 action client on rmw_cyclonedds_cpp runs /himm/distill_rules: send_goal,
// feedback, get_result and the status topic, each service sample behind rmw_cyclonedds's
// header; get_result and cancel_goal about an id never sent answer UNKNOWN and
// ERROR_UNKNOWN_GOAL_ID. The extraction it ran stays: himmctl and a second goal skip it.
TEST_F(CycloneClientTest, ANodeOnRmwCycloneddsRunsTheDistillRulesAction) {
  const auto first = himm::Run(HIMM_CYCLONE_ACTION_CLIENT_BIN, ActionArgs({"--probe-unknown"}));
  const json a = Parse(first);
  ASSERT_FALSE(a.is_null());
  EXPECT_EQ(a["unknown"]["answered"], true);
  EXPECT_EQ(a["unknown"]["get_result_status"], 0) << "action_msgs/GoalStatus STATUS_UNKNOWN";
  EXPECT_EQ(a["unknown"]["cancel_return_code"], 2) << "ERROR_UNKNOWN_GOAL_ID";
  EXPECT_EQ(a["unknown"]["canceling"], 0);
  EXPECT_EQ(a["accepted"], true);
  ASSERT_EQ(a["feedback"].size(), 1u) << a.dump();
  EXPECT_EQ(a["feedback"][0], json({{"done", 1}, {"total", 1}, {"episode_id", "room-train-0001"}}));
  EXPECT_EQ(a["result"]["status"], 4) << "SUCCEEDED: " << a.dump();
  EXPECT_EQ(a["result"]["code"], 0);
  EXPECT_EQ(a["result"]["extracted"], 1);
  EXPECT_EQ(a["result"]["episodes"], json::array({"room-train-0001"}));
  EXPECT_EQ(a["status_topic"], 4) << "the goal's state on the status topic";

  const json ctl = Ctl({"rules", "extract", "--split", "train"});
  EXPECT_EQ(ctl["skipped"], 1) << ctl.dump();
  const json again = Parse(himm::Run(HIMM_CYCLONE_ACTION_CLIENT_BIN, ActionArgs({})));
  ASSERT_FALSE(again.is_null());
  EXPECT_EQ(again["result"]["skipped"], 1) << again.dump();
  EXPECT_EQ(again["result"]["extracted"], 0);
}

// A ROS 2 node on rmw_fastrtps_cpp: the message alone, correlated by the related sample
// identity; it gets every reply of the service and keeps its own.
TEST_F(CycloneClientTest, ANodeOnRmwFastrtpsGetsItsRecall) {
  for (int run = 0; run < 3; ++run) {
    const json f = RmwFastrtps();
    ASSERT_FALSE(f.is_null());
    EXPECT_EQ(f["server_status_call"]["code"], 0) << f.dump();
    EXPECT_EQ(f["recall_call"]["code"], 0) << f.dump();
    EXPECT_EQ(f["server_status"]["episodes"], 2);
    ExpectRecallAsHimmctl(f["recall"]);
  }
}

// Both layouts and a plain client on the same services at once: each takes only its own
// replies (a reply with rmw_cyclonedds's header is garbage to the others, and theirs to it).
TEST_F(CycloneClientTest, BothMiddlewaresAndPlainClientsAtOnceEachGetTheirOwnReplies) {
  ChildProcess rmw_cyclone, rmw_fastrtps, plain;
  const std::string dir = tmp_.path().string();
  ASSERT_TRUE(rmw_cyclone.Start(HIMM_CYCLONE_CLIENT_BIN, ClientArgs({"--rmw", "cyclonedds"}),
                                dir + "/rmw-cyclone.json", dir + "/rmw-cyclone.err"));
  ASSERT_TRUE(rmw_fastrtps.Start(HIMM_RMW_FASTRTPS_CLIENT_BIN, ClientArgs({}),
                                 dir + "/rmw-fastrtps.json", dir + "/rmw-fastrtps.err"));
  ASSERT_TRUE(plain.Start(HIMM_CYCLONE_CLIENT_BIN, ClientArgs({}), dir + "/plain.json",
                          dir + "/plain.err"));
  for (auto [child, name] : {std::pair{&rmw_cyclone, "rmw-cyclone"},
                             {&rmw_fastrtps, "rmw-fastrtps"},
                             {&plain, "plain"}}) {
    EXPECT_EQ(child->Wait(), 0) << name << ": " << ReadTextFile(dir + "/" + name + ".err");
    const json j = json::parse(ReadTextFile(dir + "/" + name + ".json"), nullptr, false);
    ASSERT_FALSE(j.is_discarded()) << name;
    EXPECT_EQ(j["recall_call"]["code"], 0) << name << ": " << j.dump();
    ExpectRecallAsHimmctl(j["recall"]);
  }
}

// The reply gate on its own: a requester whose reply reader himmd has not matched when the
// request arrives. Its reader starts in another partition and joins the test's only after
// the request went out; the request names it (related sample identity, as rmw_fastrtps and
// libhimm_client do). himmd holds the reply and writes it the moment the reader matches;
// with dds.reply_wait_ms 0 it writes at once, to no one, and the reply is lost.
class ReplyGateTest : public ::testing::Test {
 protected:
  // Sends one ServerStatus request before its reply reader can match, moves the reader into
  // the test's partition 300 ms later and returns whether the reply came within 3 s.
  bool ReplyArrivesForALateReader(const std::vector<std::string>& himmd_args) {
    namespace fdds = eprosima::fastdds::dds;
    const wire::DdsOptions dds = IsolatedDds();
    Himmd server(tmp_.file("himm.db"), dds, himmd_args);
    server.Start();
    EXPECT_TRUE(ConnectClient(dds)) << "himmd serves";
    auto p = wire::CreateParticipant(dds, "himm-test-late-reader");
    EXPECT_TRUE(p.ok());
    if (!p.ok()) return false;
    using Svc = wire::ServerStatusService;
    fdds::TypeSupport req(new Svc::RequestType());
    fdds::TypeSupport rep(new Svc::ResponseType());
    req.register_type(*p);
    rep.register_type(*p);
    fdds::PublisherQos pub_qos = fdds::PUBLISHER_QOS_DEFAULT;
    pub_qos.partition().push_back(dds.partition.c_str());
    fdds::SubscriberQos sub_qos = fdds::SUBSCRIBER_QOS_DEFAULT;
    sub_qos.partition().push_back((dds.partition + "-not-yet").c_str());
    auto* pub = (*p)->create_publisher(pub_qos);
    auto* sub = (*p)->create_subscriber(sub_qos);
    auto* writer =
        pub->create_datawriter((*p)->create_topic(wire::RequestTopic(Svc::kName),
                                                  req.get_type_name(), fdds::TOPIC_QOS_DEFAULT),
                               wire::ServiceWriterQos(dds));
    auto* reader =
        sub->create_datareader((*p)->create_topic(wire::ReplyTopic(Svc::kName), rep.get_type_name(),
                                                  fdds::TOPIC_QOS_DEFAULT),
                               wire::ServiceReaderQos());
    for (int i = 0; i < 500; ++i) {
      fdds::PublicationMatchedStatus matched;
      writer->get_publication_matched_status(matched);
      if (matched.current_count > 0) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    Svc::Request request;
    request.header().client_id("late-reader");
    request.header().request_id(1);
    eprosima::fastrtps::rtps::WriteParams params;
    params.related_sample_identity().writer_guid() = reader->guid();
    EXPECT_TRUE(writer->write(&request, params));
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    sub_qos.partition().clear();
    sub_qos.partition().push_back(dds.partition.c_str());
    EXPECT_EQ(sub->set_qos(sub_qos), ReturnCode_t::RETCODE_OK);
    bool answered = false;
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(3);
    while (!answered && std::chrono::steady_clock::now() < until) {
      Svc::Response reply;
      fdds::SampleInfo info;
      while (reader->take_next_sample(&reply, &info) == ReturnCode_t::RETCODE_OK) {
        answered |= info.valid_data && reply.header().client_id() == "late-reader" &&
                    reply.status().code() == 0;
      }
      reader->wait_for_unread_message(eprosima::fastrtps::Duration_t(0, 50'000'000));
    }
    wire::DeleteParticipant(*p);
    if (HasFailure()) std::cerr << "---- himmd log\n" << server.Log() << "\n";
    return answered;
  }

  TempDir tmp_;
};

TEST_F(ReplyGateTest, AReplyWaitsForItsReaderToMatch) {
  EXPECT_TRUE(ReplyArrivesForALateReader({}));
}

TEST_F(ReplyGateTest, WithoutTheWaitTheReplyToALateReaderIsLost) {
  EXPECT_FALSE(ReplyArrivesForALateReader({"--set", "dds.reply_wait_ms=0"}));
}

}  // namespace
}  // namespace himm::testing
