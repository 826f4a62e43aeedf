// himm-recorder against a real himmd: a "camera driver" (himm-bag-play, plain Fast DDS)
// publishes a recording live under ROS 2 names and QoS — JPEG colour, aligned depth,
// camera_info, /tf from a moving base, /tf_static for the camera mount, a detector's
// results — and the recorder, configured by its YAML alone, stores the keyframes that
// `himmctl import-bag` stores of the same recording, posed the same, and says so on
// /diagnostics.

#include <gtest/gtest.h>
#include <signal.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <thread>

#include "../unit/test_util.h"
#include "bag_fixtures.h"
#include "fake_chat.h"
#include "harness.h"
#include "himm/bridge/bag_import.h"
#include "himm/common/child_process.h"
#include "ros2/diagnostic_msgsPubSubTypes.h"
#include "topic_reader.h"
#include "trigger_client.h"

namespace himm::testing {
namespace recorder_test {
namespace {

using json = nlohmann::json;

constexpr const char* kColour = "/camera/color/image_raw/compressed";

class RecorderTest : public ServedTest {
 protected:
  void SetUp() override {
    ServedTest::SetUp();
    // A namespace of this test's own: tests running at once publish the same topics.
    ns_ = "/robot_" + std::to_string(getpid());
  }
  void TearDown() override {
    if (recorder_.running()) recorder_.Stop(SIGKILL);
  }

  // The test recording (bag_fixtures.h) as an MCAP file, colour under image_transport's
  // compressed name.
  std::string WriteBag(const std::string& name, double speed_mps = 0.5) {
    const std::string path = tmp_.file(name);
    const Recording r = MovingCamera(kColour, speed_mps);
    WriteMcap(path, r.topics, r.records, {});
    return path;
  }

  // The feed's options of the un-namespaced recording, as the recorder's config gives them.
  static bridge::FeedOptions Feed() {
    bridge::FeedOptions o;
    o.topics.colour = kColour;
    o.topics.detections = "/detections";
    return o;
  }

  // The recorder's YAML: the namespaced topics, both DDS sides pinned to loopback.
  std::string WriteConfig(const std::string& extra = "", const std::string& colour = kColour,
                          bool detector = true) {
    const std::string path = tmp_.file("recorder.yaml");
    const std::string dds = "domain: " + std::to_string(dds_.domain) +
                            "\n  interfaces: [127.0.0.1]\n  initial_peers: [127.0.0.1]\n";
    std::ofstream(path) << "robot_id: tb4\nenvironment_id: lab\n"
                        << "topics:\n  colour: " << ns_ << colour << "\n  depth: " << ns_
                        << "/camera/aligned_depth_to_color/image_raw\n  camera_info: " << ns_
                        << "/camera/color/camera_info\n  detections: \""
                        << (detector ? ns_ + "/detections" : "") << "\"\n  tf: " << ns_
                        << "/tf\n  tf_static: " << ns_ << "/tf_static\n"
                        << "ros:\n  " << dds << "himm:\n  " << dds
                        << "  partition: " << dds_.partition << "\n"
                        << extra;
    return path;
  }

  void StartRecorder(const std::vector<std::string>& extra = {}) {
    std::vector<std::string> args = {"--config", WriteConfig(), "--json", "--log-level", "info"};
    args.insert(args.end(), extra.begin(), extra.end());
    ASSERT_TRUE(recorder_.Start(HIMM_RECORDER_BIN, args, tmp_.file("recorder.out"),
                                tmp_.file("recorder.err")));
  }

  ProcessResult Play(const std::string& bag, const std::vector<std::string>& extra = {}) {
    std::vector<std::string> args = {bag,           "--domain",    std::to_string(dds_.domain),
                                     "--interface", "127.0.0.1",   "--peer",
                                     "127.0.0.1",   "--namespace", ns_};
    args.insert(args.end(), extra.begin(), extra.end());
    return himm::Run(BAG_PLAY_BIN, args, 60000);
  }

  // SIGINT: the recorder sends what it holds, ends the episode and prints its summary.
  json StopRecorder() {
    std::this_thread::sleep_for(std::chrono::milliseconds(500));  // the held frames' wait
    const int code = recorder_.Stop(SIGINT);
    const std::string out = ReadTextFile(tmp_.file("recorder.out"));
    EXPECT_EQ(code, 0) << out << ReadTextFile(tmp_.file("recorder.err"));
    return json::accept(out) ? json::parse(out) : json();
  }

  std::string RecorderLog() const { return ReadTextFile(tmp_.file("recorder.err")); }

  std::string ns_;
  ChildProcess recorder_;
};

TEST_F(RecorderTest, ALiveRobotIsStoredAsItsBagImportStoresIt) {
  const std::string bag = WriteBag("rec.mcap");
  std::vector<Observation> expected;
  auto imported = bridge::ImportBag(bag, Feed(), [&](Observation o) {
    expected.push_back(std::move(o));
    return Status::Ok();
  });
  ASSERT_TRUE(imported.ok()) << imported.status().ToString();
  ASSERT_GE(expected.size(), 4u);

  StartRecorder({"--episode-id", "live"});
  const ProcessResult played = Play(bag);
  ASSERT_EQ(played.exit_code, 0) << played.err << RecorderLog();
  // /diagnostics on the robot's domain, as rqt_robot_monitor reads it (ROS 2 topics have no
  // partition): the recorder's figures once a second.
  wire::DdsOptions ros = dds_;
  ros.partition.clear();
  TopicReader<diagnostic_msgs::msg::DiagnosticArray,
              diagnostic_msgs::msg::DiagnosticArrayPubSubType>
      diagnostics(ros, "rt/diagnostics", wire::TopicReaderQos(1));
  // An array is up to a second old: wait for one with the whole recording in it.
  std::map<std::string, std::string> feed;
  for (int i = 0; i < 50 && (feed["stored"] != std::to_string(expected.size()) ||
                             feed["received colour"] != "20");
       ++i) {
    const auto arrays = diagnostics.WaitFor(static_cast<size_t>(i) + 1, 500);  // a new one
    for (const auto& array : arrays) {
      for (const auto& status : array.status()) {
        if (status.name() != "himm-recorder: feed") continue;
        for (const auto& kv : status.values()) feed[kv.key()] = kv.value();
      }
    }
  }
  EXPECT_EQ(feed["stored"], std::to_string(expected.size())) << RecorderLog();
  EXPECT_EQ(feed["received colour"], "20");
  EXPECT_EQ(feed["episode"], "live");
  const json summary = StopRecorder();
  EXPECT_EQ(summary["received"]["colour"], 20) << summary.dump(2) << RecorderLog();
  EXPECT_EQ(summary["received"]["depth"], 20);
  EXPECT_EQ(summary["stored"], expected.size()) << summary.dump(2) << RecorderLog();
  EXPECT_EQ(summary["unsent"], 0);
  EXPECT_EQ(summary["episodes"], 1);

  auto episode = client_->GetEpisode("live");
  ASSERT_TRUE(episode.ok()) << episode.status().ToString() << RecorderLog();
  EXPECT_EQ(episode->robot_id, "tb4");
  EXPECT_EQ(episode->environment_id, "lab");
  EXPECT_TRUE(episode->ended()) << "SIGINT ends the episode";
  ASSERT_EQ(episode->observation_count, expected.size());
  for (uint32_t step = 0; step < expected.size(); ++step) {
    auto stored = client_->GetObservation("live", step, true);
    ASSERT_TRUE(stored.ok()) << stored.status().ToString();
    const Observation& o = stored->observation;
    const Observation& e = expected[step];
    EXPECT_EQ(o.stamp_ns, e.stamp_ns) << "step " << step;
    EXPECT_LT((o.pose.position - e.pose.position).norm(), 1e-6) << "step " << step;
    EXPECT_LT(o.pose.orientation.angularDistance(e.pose.orientation), 1e-6) << "step " << step;
    EXPECT_EQ(o.intrinsics, e.intrinsics);
    ASSERT_EQ(o.regions.size(), 1u) << "the detector's chair";
    EXPECT_EQ(o.regions[0].label, "chair");
  }
}

TEST_F(RecorderTest, ARobotStandingStillStoresItsFirstViewOnly) {
  const std::string bag = WriteBag("still.mcap", 0.0);
  StartRecorder();
  const ProcessResult played = Play(bag);
  ASSERT_EQ(played.exit_code, 0) << played.err << RecorderLog();
  const json summary = StopRecorder();
  EXPECT_EQ(summary["received"]["colour"], 20) << summary.dump(2);
  EXPECT_EQ(summary["stored"], 1) << summary.dump(2) << RecorderLog();
  EXPECT_GT(summary["dropped"]["not_moved"].get<int>() + summary["dropped"]["too_soon"].get<int>(),
            10)
      << summary.dump(2);
}

TEST_F(RecorderTest, TheCameraStoppingAndResumingKeepsTheEpisodeUntilTheIdleTimeout) {
  const std::string bag = WriteBag("rec.mcap");
  // The camera stops 0.6 s in for 1.2 s (/tf goes on): within the 5 s idle timeout, one
  // episode goes on after it.
  StartRecorder({"--episode-id", "paused", "--idle-timeout", "5"});
  const ProcessResult played = Play(bag, {"--pause-at", "0.6", "--pause-for", "1.2"});
  ASSERT_EQ(played.exit_code, 0) << played.err << RecorderLog();
  ASSERT_TRUE(recorder_.running()) << "the recorder keeps running when the camera stops";
  const json summary = StopRecorder();
  EXPECT_EQ(summary["episodes"], 1) << summary.dump(2);
  auto episode = client_->GetEpisode("paused");
  ASSERT_TRUE(episode.ok()) << episode.status().ToString() << RecorderLog();
  ASSERT_GE(episode->observation_count, 2u);
  auto last = client_->GetObservation("paused", episode->observation_count - 1, false);
  ASSERT_TRUE(last.ok());
  EXPECT_GT(last->observation.stamp_ns, kRecordingStart + 1'800'000'000)
      << "frames after the pause were stored";

  // With a 0.5 s idle timeout the same pause ends the first episode; the frames after it
  // make a second one.
  StartRecorder({"--episode-id", "idle", "--idle-timeout", "0.5"});
  const ProcessResult again = Play(bag, {"--pause-at", "0.6", "--pause-for", "1.2"});
  ASSERT_EQ(again.exit_code, 0) << again.err << RecorderLog();
  const json two = StopRecorder();
  EXPECT_EQ(two["episodes"], 2) << two.dump(2) << RecorderLog();
  auto first = client_->GetEpisode("idle");
  ASSERT_TRUE(first.ok()) << first.status().ToString() << RecorderLog();
  EXPECT_TRUE(first->ended());
  auto second = client_->GetEpisode("idle-2");
  ASSERT_TRUE(second.ok()) << second.status().ToString() << RecorderLog();
  EXPECT_TRUE(second->ended());
}

// An operator's `ros2 service call /tb4/recorder/begin_episode std_srvs/srv/Trigger`: with
// recorder.begin service nothing is stored until begin_episode, which opens the episode at
// once; end_episode sends what was received and ends it; calls out of turn say why.
TEST_F(RecorderTest, TheBeginAndEndServicesBoundTheEpisode) {
  const std::string bag = WriteBag("rec.mcap");
  const std::string services = ns_ + "/recorder";
  const std::string config = WriteConfig("recorder:\n  begin: service\n  services: " + services +
                                         "\n  episode_id: called\n");
  ASSERT_TRUE(recorder_.Start(HIMM_RECORDER_BIN, {"--config", config, "--json"},
                              tmp_.file("recorder.out"), tmp_.file("recorder.err")));
  wire::DdsOptions ros = dds_;
  ros.partition.clear();
  TriggerClient begin(ros, services + "/begin_episode");
  TriggerClient end(ros, services + "/end_episode");

  // Not recording yet: the frames are counted and dropped.
  ProcessResult played = Play(bag);
  ASSERT_EQ(played.exit_code, 0) << played.err << RecorderLog();
  auto refused = end.Call();
  ASSERT_TRUE(refused.has_value()) << "end_episode answered" << RecorderLog();
  EXPECT_FALSE(refused->success());
  EXPECT_NE(refused->message().find("no episode is being recorded"), std::string::npos)
      << refused->message();

  auto begun = begin.Call();
  ASSERT_TRUE(begun.has_value()) << "begin_episode answered" << RecorderLog();
  EXPECT_TRUE(begun->success()) << begun->message();
  EXPECT_EQ(begun->message(), "episode called begun");
  auto again = begin.Call();
  ASSERT_TRUE(again.has_value());
  EXPECT_FALSE(again->success());
  EXPECT_NE(again->message().find("episode called is being recorded"), std::string::npos)
      << again->message();
  // himmd has the episode before its first keyframe.
  auto open = client_->GetEpisode("called");
  for (int i = 0; i < 100 && !open.ok(); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    open = client_->GetEpisode("called");
  }
  ASSERT_TRUE(open.ok()) << open.status().ToString() << RecorderLog();
  EXPECT_FALSE(open->ended());

  played = Play(bag);
  ASSERT_EQ(played.exit_code, 0) << played.err << RecorderLog();
  std::this_thread::sleep_for(std::chrono::milliseconds(500));  // the held frames' wait
  auto ended = end.Call();
  ASSERT_TRUE(ended.has_value()) << "end_episode answered" << RecorderLog();
  EXPECT_TRUE(ended->success()) << ended->message();
  auto episode = client_->GetEpisode("called");
  ASSERT_TRUE(episode.ok()) << episode.status().ToString();
  EXPECT_TRUE(episode->ended()) << "end_episode ended it";
  ASSERT_GE(episode->observation_count, 4u) << RecorderLog();
  EXPECT_EQ(ended->message(), "episode called ended with " +
                                  std::to_string(episode->observation_count) + " keyframes");

  const json summary = StopRecorder();
  EXPECT_EQ(summary["received"]["colour"], 40) << summary.dump(2);
  EXPECT_EQ(summary["dropped"]["not_recording"], 40) << "the first play, colour and depth";
  EXPECT_EQ(summary["stored"], episode->observation_count) << summary.dump(2);
  EXPECT_EQ(summary["episodes"], 1) << summary.dump(2);
}

// A robot whose nodes run on Cyclone DDS (rmw_cyclonedds_cpp): its camera driver publishes
// raw rgb8 colour, 16UC1 depth, camera_info and /tf through Cyclone, and it begins and ends
// the episode through the recorder's services in rmw_cyclonedds's layout. Every keyframe is
// one of the frames it sent, posed as its /tf says.
TEST_F(RecorderTest, ACycloneDdsRobotFeedsTheRecorderAndCallsItsServices) {
  const std::string services = ns_ + "/recorder";
  const std::string config = WriteConfig(
      "recorder:\n  begin: service\n  services: " + services + "\n  episode_id: cyclone\n",
      "/camera/color/image_raw");
  ASSERT_TRUE(recorder_.Start(HIMM_RECORDER_BIN, {"--config", config, "--json"},
                              tmp_.file("recorder.out"), tmp_.file("recorder.err")));
  const ProcessResult camera =
      himm::Run(HIMM_CYCLONE_CAMERA_BIN,
                {"--domain", std::to_string(dds_.domain), "--interface", "127.0.0.1", "--peer",
                 "127.0.0.1", "--namespace", ns_, "--frames", "20", "--fps", "10", "--speed", "0.5",
                 "--begin", services + "/begin_episode", "--end", services + "/end_episode"},
                120000);
  ASSERT_EQ(camera.exit_code, 0) << camera.err << RecorderLog();
  ASSERT_TRUE(json::accept(camera.out)) << camera.out;
  const json sent = json::parse(camera.out);
  EXPECT_TRUE(sent["begin"]["success"]) << sent.dump(2);
  EXPECT_EQ(sent["begin"]["message"], "episode cyclone begun");
  EXPECT_TRUE(sent["end"]["success"]) << sent.dump(2) << RecorderLog();

  auto episode = client_->GetEpisode("cyclone");
  ASSERT_TRUE(episode.ok()) << episode.status().ToString() << RecorderLog();
  EXPECT_TRUE(episode->ended()) << "end_episode ended it";
  ASSERT_GE(episode->observation_count, 3u) << RecorderLog();
  EXPECT_EQ(sent["end"]["message"], "episode cyclone ended with " +
                                        std::to_string(episode->observation_count) + " keyframes");
  std::map<int64_t, double> base_x;  // the base's x at each frame's stamp
  for (const json& f : sent["frames"]) base_x[f["stamp_ns"].get<int64_t>()] = f["x"].get<double>();
  const Eigen::Quaterniond optical(0.5, -0.5, 0.5, -0.5);
  for (uint32_t step = 0; step < episode->observation_count; ++step) {
    auto stored = client_->GetObservation("cyclone", step, false);
    ASSERT_TRUE(stored.ok()) << stored.status().ToString();
    const Observation& o = stored->observation;
    ASSERT_TRUE(base_x.contains(o.stamp_ns)) << "step " << step << " is a frame sent";
    const Eigen::Vector3d camera(base_x[o.stamp_ns] + 0.1, 0, 1.0);  // base and mount
    EXPECT_LT((o.pose.position - camera).norm(), 1e-6) << "step " << step;
    EXPECT_LT(o.pose.orientation.angularDistance(optical), 1e-6) << "step " << step;
    EXPECT_EQ(o.intrinsics.width, 320u);
    EXPECT_EQ(o.intrinsics.fx, 300);
  }
  const json summary = StopRecorder();
  EXPECT_EQ(summary["received"]["colour"], 20) << summary.dump(2);
  EXPECT_EQ(summary["received"]["depth"], 20) << summary.dump(2);
  EXPECT_EQ(summary["dropped"]["not_recording"], 0) << summary.dump(2);
  EXPECT_EQ(summary["episodes"], 1);
}

// A robot without a detector: the recorder asks a served vision-language model (a local
// server speaking the chat-completions protocol) for each keyframe's regions before it sends
// it, and they are stored as the robot's own.
TEST_F(RecorderTest, ARobotWithoutADetectorSendsTheServedModelsRegions) {
  FakeChat chat;
  chat.Answer("propose_regions", {R"({"regions": [{"label": "chair", "confidence": 70,
                                       "box": {"x": 4, "y": 4, "width": 20, "height": 16}}]})"});
  const std::string bag = WriteBag("rec.mcap");
  const std::string config = WriteConfig(
      "regions:\n  propose: remote\n  base_url: " + chat.base_url() + "\n  model: robot-vlm\n",
      kColour, /*detector=*/false);
  ASSERT_TRUE(recorder_.Start(HIMM_RECORDER_BIN,
                              {"--config", config, "--json", "--episode-id", "proposed"},
                              tmp_.file("recorder.out"), tmp_.file("recorder.err")));
  const ProcessResult played = Play(bag);
  ASSERT_EQ(played.exit_code, 0) << played.err << RecorderLog();
  std::this_thread::sleep_for(std::chrono::milliseconds(1000));  // the last proposals
  const json summary = StopRecorder();
  const int stored = summary["stored"].get<int>();
  ASSERT_GE(stored, 4) << summary.dump(2) << RecorderLog();
  EXPECT_EQ(summary["regions"]["proposed"], stored) << summary.dump(2) << RecorderLog();
  EXPECT_EQ(summary["regions"]["failed"], 0);
  EXPECT_EQ(static_cast<int>(chat.seen().size()), stored) << "one request per keyframe";
  for (int step = 0; step < stored; ++step) {
    auto o = client_->GetObservation("proposed", static_cast<uint32_t>(step), false);
    ASSERT_TRUE(o.ok()) << o.status().ToString();
    ASSERT_EQ(o->observation.regions.size(), 1u) << "step " << step;
    const Region& r = o->observation.regions[0];
    EXPECT_EQ(r.label, "chair");
    EXPECT_EQ(r.source, "") << "the robot's own";
    EXPECT_EQ(r.box, (Box2D{4, 4, 20, 16}));
  }
  for (const auto& s : chat.seen()) {
    EXPECT_EQ(s.model, "robot-vlm");
    EXPECT_EQ(s.decodable_images, 1);
  }
}

// himmd killed mid-episode and started again: the observations it had not acknowledged are
// sent again until it has them, none lost, none stored twice.
TEST_F(RecorderTest, AHimmdKilledMidEpisodeLosesNothingTheRecorderHeld) {
  const std::string bag = WriteBag("rec.mcap");
  size_t expected = 0;
  ASSERT_TRUE(bridge::ImportBag(bag, Feed(), [&](Observation) {
                ++expected;
                return Status::Ok();
              }).ok());
  StartRecorder({"--episode-id", "outage"});
  // The 2 s recording played over 12 s; himmd is killed once the recorder has opened the
  // episode and is down for 7 s, longer than a call's deadline (5 s), so that calls fail and
  // their observations wait to be sent again.
  std::thread outage([&] {
    for (int i = 0; i < 300 && RecorderLog().find("event=episode_open") == std::string::npos; ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    EXPECT_EQ(server_->Stop(SIGKILL), 128 + SIGKILL);
    std::this_thread::sleep_for(std::chrono::seconds(7));
    server_->Start();
  });
  const ProcessResult played = Play(bag, {"--rate", "0.1667"});
  outage.join();
  ASSERT_EQ(played.exit_code, 0) << played.err << RecorderLog();
  ASSERT_TRUE(client_->WaitForServer(20000).ok());
  // Past the client's deadline (5 s) and the pause before a resend (1 s).
  std::this_thread::sleep_for(std::chrono::seconds(8));
  const json summary = StopRecorder();
  EXPECT_EQ(summary["unsent"], 0) << summary.dump(2) << RecorderLog();
  EXPECT_EQ(summary["lost"], 0);
  EXPECT_GT(summary["send_failures"], 0)
      << "the outage did not reach the recorder: " << summary.dump(2) << RecorderLog();
  EXPECT_EQ(summary["stored"].get<size_t>() + summary["duplicates"].get<size_t>(), expected)
      << summary.dump(2);
  auto episode = client_->GetEpisode("outage");
  ASSERT_TRUE(episode.ok()) << episode.status().ToString() << RecorderLog();
  EXPECT_EQ(episode->observation_count, expected) << RecorderLog();
  EXPECT_TRUE(episode->ended());
}

// A careless or hostile publisher: on every topic, beside the recording's messages, random
// bytes and messages cut in half. The recorder refuses each one, counted, keeps running and
// stores exactly what the clean recording gives.
TEST_F(RecorderTest, GarbageOnEveryTopicIsCountedAndStoresNothingOfItsOwn) {
  const Recording clean = MovingCamera(kColour);
  const std::string clean_bag = tmp_.file("clean.mcap");
  WriteMcap(clean_bag, clean.topics, clean.records, {});
  size_t expected = 0;
  ASSERT_TRUE(bridge::ImportBag(clean_bag, Feed(), [&](Observation) {
                ++expected;
                return Status::Ok();
              }).ok());
  Recording hostile = clean;
  hostile.records.clear();
  std::mt19937 rng(7);
  size_t garbage = 0;
  for (size_t i = 0; i < clean.records.size(); ++i) {
    // Every other message, so every topic gets some, right before it: the one /tf_static
    // message stays the last of its kind (a transient-local history of one keeps the last).
    const BagRecord& r = clean.records[i];
    if (i % 2 == 0) {
      std::vector<uint8_t> noise(1 + rng() % 300);
      for (uint8_t& b : noise) b = static_cast<uint8_t>(rng());
      hostile.records.push_back({r.topic_id, r.stamp_ns - 2, noise});
      hostile.records.push_back(
          {r.topic_id, r.stamp_ns - 1,
           std::vector<uint8_t>(r.data.begin(), r.data.begin() + (r.data.size() + 1) / 2)});
      garbage += 2;
    }
    hostile.records.push_back(r);
  }
  const std::string bag = tmp_.file("hostile.mcap");
  WriteMcap(bag, hostile.topics, hostile.records, {});

  StartRecorder({"--episode-id", "hostile"});
  const ProcessResult played = Play(bag);
  ASSERT_EQ(played.exit_code, 0) << played.err << RecorderLog();
  ASSERT_TRUE(recorder_.running()) << RecorderLog();
  const json summary = StopRecorder();
  EXPECT_EQ(summary["stored"], expected) << summary.dump(2) << RecorderLog();
  const uint64_t refused =
      summary["unreadable"].get<uint64_t>() + summary["dropped"]["undecodable"].get<uint64_t>();
  EXPECT_GE(refused, garbage * 9 / 10) << summary.dump(2);
  EXPECT_NE(RecorderLog().find("event=message_refused"), std::string::npos);
}

TEST_F(RecorderTest, ABadConfigurationIsRefusedNamingTheKey) {
  const std::string path = WriteConfig("keyframes:\n  min_translation: 0.5\n");
  const ProcessResult r = himm::Run(HIMM_RECORDER_BIN, {"--config", path}, 20000);
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("unknown key 'keyframes.min_translation'"), std::string::npos) << r.err;
  std::ofstream(tmp_.file("no-env.yaml")) << "robot_id: tb4\n";
  const ProcessResult no_env =
      himm::Run(HIMM_RECORDER_BIN, {"--config", tmp_.file("no-env.yaml")}, 20000);
  EXPECT_EQ(no_env.exit_code, 2) << no_env.err;
  EXPECT_NE(no_env.err.find("environment_id is required"), std::string::npos) << no_env.err;
}

}  // namespace
}  // namespace recorder_test
}  // namespace himm::testing
