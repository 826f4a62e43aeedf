// himmd against hostile and careless clients: malformed CDR on every service, decoder
// amplification, implausible geometry, oversized images. Each input goes to a real himmd
// process over DDS; each test checks the reply where one is possible, that the process is
// alive and serving, that stored data is intact, and that a restart is clean.

#include <gtest/gtest.h>
#include <signal.h>

#include <filesystem>
#include <fstream>
#include <random>
#include <thread>
#include <tuple>

#include "../unit/test_util.h"
#include "harness.h"
#include "himm/wire/actions.h"
#include "himm/wire/convert.h"
#include "himm/wire/services.h"
#include "raw_dds.h"

namespace himm::testing {
namespace robustness_test {
namespace {

class RobustnessTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dds_ = IsolatedDds();
    server_ = std::make_unique<Himmd>(tmp_.file("himm.db"), dds_, extra_args_);
    server_->Start();
    client_ = ConnectClient(dds_);
    ASSERT_TRUE(client_);
  }

  void TearDown() override {
    if (HasFailure()) std::cerr << "---- himmd log\n" << server_->Log() << "\n";
  }

  // himmd is still running and answers a normal call.
  void ExpectServing() {
    ASSERT_TRUE(server_->running());
    auto st = client_->ServerStatus();
    ASSERT_TRUE(st.ok()) << st.status().ToString();
  }

  // Stops himmd with SIGTERM (it must exit 0), starts it again and checks it serves.
  void ExpectCleanRestart() {
    EXPECT_EQ(server_->Stop(SIGTERM), 0);
    server_->Start();
    ASSERT_TRUE(client_->WaitForServer(10000).ok());
    auto st = client_->ServerStatus(/*check_integrity=*/true, {10000});
    ASSERT_TRUE(st.ok()) << st.status().ToString();
    EXPECT_EQ(st->integrity, "ok");
  }

  // Peak resident memory of himmd so far, from /proc.
  size_t PeakRssBytes() const {
    std::ifstream in("/proc/" + std::to_string(server_->pid()) + "/status");
    std::string line;
    while (std::getline(in, line)) {
      if (line.rfind("VmHWM:", 0) == 0) return std::stoull(line.substr(6)) * 1024;
    }
    return 0;
  }

  std::vector<std::string> extra_args_;
  TempDir tmp_;
  wire::DdsOptions dds_;
  std::unique_ptr<Himmd> server_;
  std::unique_ptr<client::Client> client_;
};

template <typename Svc>
typename Svc::Request RequestWithIds(const std::string& client_id, uint64_t request_id) {
  typename Svc::Request req;
  req.header().client_id(client_id);
  req.header().request_id(request_id);
  return req;
}

// The 33-byte request of the report: check_integrity as a boolean byte of 2.
TEST_F(RobustnessTest, BadBooleanByteIsAnsweredNotFatal) {
  RawRequester<wire::ServerStatusService> raw(dds_);
  ASSERT_TRUE(raw.WaitMatched());
  auto req = RequestWithIds<wire::ServerStatusService>("cl-raw", 1);
  req.check_integrity(true);
  auto bytes = Encode<wire::ServerStatusService>(req);
  ASSERT_EQ(bytes.size(), 33u);
  bytes.back() = 2;
  auto reply = raw.Call(bytes, "cl-raw", 1);
  ASSERT_TRUE(reply) << "no reply to a request with a readable header";
  EXPECT_EQ(reply->code(), Code::kInvalidArgument);
  EXPECT_NE(reply->message().find("request could not be decoded"), std::string::npos);
  EXPECT_NE(reply->message().find("check_integrity: boolean byte is 2"), std::string::npos)
      << reply->message();
  ExpectServing();
  EXPECT_NE(server_->Log().find("event=request_refused service=server_status client=cl-raw"),
            std::string::npos);
}

TEST_F(RobustnessTest, UnreadableSamplesAreDroppedAndLogged) {
  RawRequester<wire::ServerStatusService> raw(dds_);
  ASSERT_TRUE(raw.WaitMatched());
  auto req = RequestWithIds<wire::ServerStatusService>("cl-raw", 2);
  const auto good = Encode<wire::ServerStatusService>(req);
  for (auto [b0, b1] : {std::pair{1, 1}, {0, 0x07}, {0, 0x10}, {0, 2}}) {
    auto bytes = good;
    bytes[0] = static_cast<uint8_t>(b0);
    bytes[1] = static_cast<uint8_t>(b1);
    raw.Send(bytes);
  }
  raw.Send({0, 1, 0, 0});  // a header and nothing else (Fast DDS sends no empty samples)
  EXPECT_FALSE(raw.WaitReply("cl-raw", 2, 1000)) << "nobody can be answered";
  ExpectServing();
  EXPECT_NE(server_->Log().find("event=request_dropped service=server_status"), std::string::npos);
  ExpectCleanRestart();
}

// An action's samples as a hostile client sends them. A goal whose body cannot be decoded
// (its goal id can) is accepted and ends ABORTED, get_result giving the reason; garbage on
// the cancel service is dropped, a cancel of the ended goal answered ERROR_GOAL_TERMINATED;
// himmd keeps serving and restarts clean.
TEST_F(RobustnessTest, HostileActionSamplesAreAnsweredOrDroppedNotFatal) {
  using Act = wire::DistillRulesAction;
  RawActionRequester<Act::SendGoalRequestType, Act::SendGoalResponseType, Act::SendGoalResponse>
      send_goal(dds_, wire::ActionService(Act::kName, "send_goal"));
  RawActionRequester<Act::GetResultRequestType, Act::GetResultResponseType, Act::GetResultResponse>
      get_result(dds_, wire::ActionService(Act::kName, "get_result"));
  RawActionRequester<wire::CancelRequestType, wire::CancelResponseType, wire::CancelResponse>
      cancel(dds_, wire::ActionService(Act::kName, "cancel_goal"));
  ASSERT_TRUE(send_goal.WaitMatched());
  ASSERT_TRUE(get_result.WaitMatched());
  ASSERT_TRUE(cancel.WaitMatched());

  Act::SendGoalRequest goal;
  for (uint8_t i = 0; i < 16; ++i) goal.goal_id().uuid()[i] = static_cast<uint8_t>(0x40 + i);
  goal.goal().split("train");
  Act::SendGoalRequestType goal_type;
  std::vector<uint8_t> bytes = EncodeSample(goal_type, goal);
  ASSERT_EQ(bytes.size(), 4u + 16u + 4u + 6u + 2u + 4u + 1u + 3u + 4u);
  // The split's length, after the 16 bytes of goal id: far past the end of the sample.
  bytes[20] = 0xff;
  bytes[21] = 0xff;
  bytes[22] = 0xff;
  bytes[23] = 0x7f;
  const auto accepted = send_goal.Call(bytes);
  ASSERT_FALSE(accepted.empty()) << "a goal with a readable id is answered";
  EXPECT_TRUE(accepted.front().accepted()) << "accepted, and ended at once with the reason";
  Act::GetResultRequest ask;
  ask.goal_id() = goal.goal_id();
  Act::GetResultRequestType ask_type;
  const auto result = get_result.Call(EncodeSample(ask_type, ask));
  ASSERT_FALSE(result.empty());
  EXPECT_EQ(result.front().status(), static_cast<int8_t>(wire::GoalState::kAborted));
  const Status why = wire::FromWire(result.front().result().status());
  EXPECT_EQ(why.code(), Code::kInvalidArgument) << why.ToString();
  EXPECT_NE(why.message().find("goal could not be decoded"), std::string::npos) << why.ToString();
  EXPECT_NE(why.message().find("split"), std::string::npos)
      << "names the field: " << why.ToString();

  // Garbage on the cancel service: nobody to answer (no goal id to read), nothing breaks.
  for (int i = 0; i < 50; ++i) cancel.Send({0, 1, 0, 0, 0xde, 0xad, static_cast<uint8_t>(i)});
  EXPECT_TRUE(cancel.Take(500).empty());
  // A cancel of that ended goal: ERROR_GOAL_TERMINATED.
  wire::CancelRequest stop;
  stop.goal_info().goal_id() = goal.goal_id();
  wire::CancelRequestType stop_type;
  const auto canceled = cancel.Call(EncodeSample(stop_type, stop));
  ASSERT_FALSE(canceled.empty());
  EXPECT_EQ(canceled.front().return_code(), static_cast<int8_t>(wire::CancelCode::kTerminated));
  ExpectServing();
  EXPECT_NE(server_->Log().find("event=goal_aborted action=distill_rules"), std::string::npos);
  ExpectCleanRestart();
}

// 255 of 256 random payloads used to end the process.
TEST_F(RobustnessTest, RandomPayloadsOnEveryService) {
  std::mt19937 rng(5);
  std::apply(
      [&](auto... svc) {
        auto flood = [&](auto s) {
          using Svc = decltype(s);
          RawRequester<Svc> raw(dds_);
          ASSERT_TRUE(raw.WaitMatched()) << Svc::kName;
          for (int i = 0; i < 256; ++i) {
            std::vector<uint8_t> bytes(2 + rng() % 200);
            for (auto& b : bytes) b = static_cast<uint8_t>(rng());
            if (i % 2 == 0) bytes[0] = 0, bytes[1] = static_cast<uint8_t>(rng() & 1);
            raw.Send(bytes);
          }
          // A well-formed request with a broken body after its header: the header of
          // client "cl-raw" ends at byte 32 (4 encapsulation; 4 length, 7 characters and 5
          // padding; 8 request_id; 4 deadline_ms).
          auto req = RequestWithIds<Svc>("cl-raw", 7);
          auto bytes = Encode<Svc>(req);
          bytes.resize(bytes.size() + 8, 0xff);
          for (size_t k = 32; k < bytes.size(); ++k) bytes[k] = 0xff;
          auto reply = raw.Call(bytes, "cl-raw", 7);
          // Some requests end with their header plus fields that 0xff bytes happen to fit;
          // whatever the answer, there is one, and it is not OK by accident of garbage.
          ASSERT_TRUE(reply) << Svc::kName;
          EXPECT_FALSE(reply->ok()) << Svc::kName;
        };
        (flood(svc), ...);
      },
      wire::AllServices{});
  ExpectServing();
  ExpectCleanRestart();
}

// A regions sequence whose declared length equals the bytes that follow: every claimed
// element used to cost ~160 bytes before decoding failed.
TEST_F(RobustnessTest, DeclaredLengthsCannotAmplifyMemory) {
  RawRequester<wire::IngestObservationService> raw(dds_);
  ASSERT_TRUE(raw.WaitMatched());
  auto req = RequestWithIds<wire::IngestObservationService>("cl-raw", 3);
  req.observation().episode_id("ep-amp");
  const auto base = Encode<wire::IngestObservationService>(req);
  req.observation().regions().resize(1);
  const auto with_region = Encode<wire::IngestObservationService>(req);
  size_t at = 0;
  while (at < base.size() && base[at] == with_region[at]) ++at;
  at &= ~size_t{3};  // the regions count
  const size_t rss_before = PeakRssBytes();
  for (size_t total : {size_t{4} << 20, size_t{16} << 20, size_t{20} << 20}) {
    std::vector<uint8_t> bytes(base.begin(), base.begin() + static_cast<long>(at));
    bytes.resize(total, 0);
    const auto claim = static_cast<uint32_t>(total - at - 4);
    for (int i = 0; i < 4; ++i) bytes[at + i] = static_cast<uint8_t>(claim >> (8 * i));
    auto reply = raw.Call(bytes, "cl-raw", 3, 4, 5000);
    ASSERT_TRUE(reply) << total;
    if (total > (17u << 20)) {
      EXPECT_EQ(reply->code(), Code::kResourceExhausted) << reply->ToString();
      EXPECT_NE(reply->message().find("over the limit of 17825792"), std::string::npos);
    } else {
      EXPECT_EQ(reply->code(), Code::kInvalidArgument) << reply->ToString();
      EXPECT_NE(reply->message().find("observation.regions: sequence claims"), std::string::npos)
          << reply->message();
    }
  }
  ExpectServing();
  // Fast DDS holds each received sample (up to 20 MB here, a few at a time); decoding adds
  // nothing near the 160x the claimed lengths once cost (3.2 GB for 20 MB).
  EXPECT_LT(PeakRssBytes() - rss_before, size_t{400} << 20);
}

// An id with a NUL inside used to be truncated and to write into another episode.
TEST_F(RobustnessTest, NulInsideAnIdIsRefused) {
  ASSERT_TRUE(client_->BeginEpisode(SampleEpisode("ep")).ok());
  RawRequester<wire::DeleteEpisodeService> raw(dds_);
  ASSERT_TRUE(raw.WaitMatched());
  auto req = RequestWithIds<wire::DeleteEpisodeService>("cl-raw", 4);
  req.episode_id("epXsecond");
  auto bytes = Encode<wire::DeleteEpisodeService>(req);
  auto x = std::find(bytes.begin() + 16, bytes.end(), 'X');
  ASSERT_NE(x, bytes.end());
  *x = 0;
  auto reply = raw.Call(bytes, "cl-raw", 4);
  ASSERT_TRUE(reply);
  EXPECT_EQ(reply->code(), Code::kInvalidArgument);
  EXPECT_NE(reply->message().find("episode_id: string holds a NUL"), std::string::npos)
      << reply->message();
  EXPECT_TRUE(client_->GetEpisode("ep").ok()) << "the episode named by the prefix is intact";
}

// Every header field is checked before the request runs: an empty or malformed client_id,
// request_id 0 and a deadline past a day are refused with the field named, and nothing runs.
TEST_F(RobustnessTest, HeaderFieldsAreCheckedBeforeAnythingRuns) {
  RawRequester<wire::BeginEpisodeService> raw(dds_);
  ASSERT_TRUE(raw.WaitMatched());
  struct Case {
    std::string client_id;
    uint64_t request_id;
    uint32_t deadline_ms;
    std::string expected;
  };
  const std::vector<Case> cases = {
      {"", 1, 0, "header.client_id is empty"},
      {"cl raw", 2, 0, "header.client_id 'cl raw' may only hold"},
      {std::string(200, 'c'), 3, 0, "header.client_id is longer than 128 bytes"},
      {"cl-raw", 0, 0, "header.request_id is 0"},
      {"cl-raw", 4, 90'000'000, "header.deadline_ms is 90000000, over a day"},
  };
  for (const Case& c : cases) {
    auto req = RequestWithIds<wire::BeginEpisodeService>(c.client_id, c.request_id);
    req.header().deadline_ms(c.deadline_ms);
    req.episode().environment_id("env");
    req.episode().robot_id("robot");
    auto bytes = Encode<wire::BeginEpisodeService>(req);
    auto reply = raw.Call(bytes, c.client_id, c.request_id);
    ASSERT_TRUE(reply) << c.expected;
    EXPECT_EQ(reply->code(), Code::kInvalidArgument) << reply->ToString();
    EXPECT_NE(reply->message().find(c.expected), std::string::npos) << reply->message();
  }
  auto episodes = client_->ListEpisodes({});
  ASSERT_TRUE(episodes.ok()) << episodes.status().ToString();
  EXPECT_TRUE(episodes->episodes.empty()) << "a refused request began an episode";
  EXPECT_NE(server_->Log().find("event=request_refused service=begin_episode client= request=1"),
            std::string::npos);
  ExpectServing();
}

// A client killed in the middle of its calls must not cut later clients off. With Fast DDS
// 2.9's shared-memory transport it could (a port left mid-transfer); himm's default
// transport on one host is UDP on loopback, where it cannot.
TEST_F(RobustnessTest, AClientKilledMidCallDoesNotCutOffTheNextOnes) {
  const std::string dir = tmp_.file("vga");
  MakeEpisode(dir, {"--steps", "40", "--width", "640", "--height", "480", "--rgb-noise", "6",
                    "--episode-id", "ep-killed-client"});
  for (int round = 0; round < 3; ++round) {
    ChildProcess ingest;
    std::vector<std::string> args = DdsArgs(dds_, true);
    args.insert(args.end(), {"ingest", dir});
    const std::string log = tmp_.file("ingest.log");
    ASSERT_TRUE(ingest.Start(HIMMCTL_BIN, args, log, log, true));
    std::this_thread::sleep_for(std::chrono::milliseconds(400 + 300 * round));
    ingest.Stop(SIGKILL);
    const auto status = Himmctl(dds_, {"--timeout", "5000", "status"});
    EXPECT_EQ(status.exit_code, 0) << "round " << round << ": " << status.err;
  }
  ExpectServing();
  // What the killed clients had acknowledged is there, and ingesting again completes it.
  const auto again = Himmctl(dds_, {"ingest", dir});
  EXPECT_EQ(again.exit_code, 0) << again.err;
  auto e = client_->GetEpisode("ep-killed-client");
  ASSERT_TRUE(e.ok());
  EXPECT_EQ(e->observation_count, 40u);
}

class GeometryTest : public RobustnessTest {
 protected:
  void SetUp() override {
    RobustnessTest::SetUp();
    ASSERT_TRUE(client_->BeginEpisode(SampleEpisode("ep-geo")).ok());
    auto first = client_->Ingest(SampleObservation("ep-geo", 0));  // at x = 1 m
    ASSERT_TRUE(first.ok()) << first.status().ToString();
  }

  // Ingests step 1 changed by `edit`; expects INVALID_ARGUMENT mentioning `why`.
  void ExpectRefused(const std::function<void(Observation&)>& edit, const std::string& why) {
    Observation o = SampleObservation("ep-geo", 1);
    edit(o);
    auto r = client_->Ingest(o);
    ASSERT_FALSE(r.ok()) << why;
    EXPECT_EQ(r.status().code(), Code::kInvalidArgument) << r.status().ToString();
    EXPECT_NE(r.status().message().find(why), std::string::npos) << r.status().message();
  }
};

// Each of these was acknowledged and then ended himmd in the mapper, at every restart.
TEST_F(GeometryTest, ImplausibleGeometryIsRefusedAtIngest) {
  ExpectRefused([](Observation& o) { o.pose.position.x() = 1e9; }, "limits.max_coordinate_m");
  ExpectRefused([](Observation& o) { o.pose.position.x() = 1e8; }, "limits.max_coordinate_m");
  ExpectRefused(
      [](Observation& o) {
        o.pose.position = {1e300, 1e300, 1.2};
      },
      "limits.max_coordinate_m");
  ExpectRefused([](Observation& o) { o.pose.position.x() = 150; }, "limits.max_map_radius_m");
  ExpectRefused([](Observation& o) { o.intrinsics.fx = o.intrinsics.fy = 0.01; }, "field of view");
  ExpectRefused(
      [](Observation& o) {
        o = SampleObservation("ep-geo", 1, 160, 120);
        o.intrinsics.fx = o.intrinsics.fy = 2;
      },
      "field of view of 177");
  ExpectRefused([](Observation& o) { o.intrinsics.fx = o.intrinsics.fy = 1e6; }, "field of view");
  // What is plausible still goes in, and the map holds both observations.
  auto ok = client_->Ingest(SampleObservation("ep-geo", 1));
  ASSERT_TRUE(ok.ok()) << ok.status().ToString();
  auto map = client_->GetMap("ep-geo");
  ASSERT_TRUE(map.ok()) << map.status().ToString();
  EXPECT_EQ(map->observations, 2u);
  EXPECT_LT(map->width, 512u);
  ExpectCleanRestart();
}

// A PNG declaring 10000x10000 pixels was decoded in full (387 MB) before its size was
// compared with the intrinsics.
TEST_F(GeometryTest, ImageSizeIsCheckedFromTheHeader) {
  ExpectRefused(
      [](Observation& o) {
        o.rgb = *EncodeRgb(cv::Mat(48, 64, CV_8UC3, cv::Scalar(1, 2, 3)), ImageEncoding::kPng);
        for (int at : {16, 20}) {  // IHDR width and height, big endian
          const uint32_t v = 10000;
          for (int i = 0; i < 4; ++i) o.rgb.data[at + i] = static_cast<uint8_t>(v >> (24 - 8 * i));
        }
      },
      "rgb image is 10000x10000 but intrinsics say 64x48");
  ExpectRefused(
      [](Observation& o) {
        o.intrinsics.width = o.intrinsics.height = 10000;
        o.intrinsics.cx = o.intrinsics.cy = 5000;
        o.intrinsics.fx = o.intrinsics.fy = 5000;
      },
      "limits.max_image_side is 8192");
  ExpectRefused(
      [](Observation& o) {
        cv::Mat depth(96, 128, CV_32FC1, cv::Scalar(1.0f));
        o.depth = *EncodeDepth(depth, ImageEncoding::kPng16Mm);
      },
      "depth image is 128x96 but intrinsics say 64x48");
  ExpectServing();
}

// An observation the map cannot take (stored under looser limits) is skipped, counted and
// logged, and is not replayed into a failure at the next start.
class StoredBadGeometryTest : public RobustnessTest {
 protected:
  StoredBadGeometryTest() {
    extra_args_ = {"--set", "limits.max_coordinate_m=1e12", "--set",
                   "limits.max_map_radius_m=1e12"};
  }
};

TEST_F(StoredBadGeometryTest, MapperSkipsWhatItCannotTake) {
  ASSERT_TRUE(client_->BeginEpisode(SampleEpisode("ep-far")).ok());
  ASSERT_TRUE(client_->Ingest(SampleObservation("ep-far", 0)).ok());
  Observation far = SampleObservation("ep-far", 1);
  far.pose.position.x() = 1e9;
  ASSERT_TRUE(client_->Ingest(far).ok());
  ASSERT_TRUE(client_->Ingest(SampleObservation("ep-far", 2)).ok());
  auto map = client_->GetMap("ep-far");
  ASSERT_TRUE(map.ok()) << map.status().ToString();
  EXPECT_EQ(map->observations, 2u) << "steps 0 and 2 are in the map, step 1 is not";
  EXPECT_LT(map->width, 512u);
  ExpectServing();
  EXPECT_NE(server_->Log().find("event=map_observation_skipped episode=ep-far"), std::string::npos);
  ExpectCleanRestart();
  auto again = client_->GetMap("ep-far");
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(again->observations, 2u);
  auto obs = client_->GetObservation("ep-far", 1, false);
  ASSERT_TRUE(obs.ok()) << "what was acknowledged is kept";
  EXPECT_EQ(obs->observation.pose.position.x(), 1e9);
}

}  // namespace
}  // namespace robustness_test
}  // namespace himm::testing
