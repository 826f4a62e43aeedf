// A fleet across hosts: himmd and robots in network namespaces of deploy/himm-testbed,
// joined by veth links and a bridge, so that every request and image crosses a real link.

#include "testbed.h"

#include <gtest/gtest.h>

#include <signal.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <future>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <thread>

#include "../unit/test_util.h"
#include "bag_fixtures.h"
#include "harness.h"
#include "himm/sim/fleet.h"
#include "small_fleet.h"

namespace himm::testing {
namespace testbed_test {
namespace {

namespace fs = std::filesystem;

// Bytes of the images of a recorded episode: what has to cross the robot's link.
uint64_t ImageBytes(const std::string& dir) {
  uint64_t total = 0;
  for (const char* sub : {"/rgb", "/depth"}) {
    for (const auto& f : fs::directory_iterator(dir + sub)) total += f.file_size();
  }
  return total;
}

class TestbedTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (auto why = Testbed::Unavailable()) GTEST_SKIP() << "no network test bed: " << *why;
    // Every host has its own network: no loopback pinning, multicast discovery on the link.
    dds_ = IsolatedDds();
    dds_.interfaces.clear();
    dds_.initial_peers.clear();
  }

  // A robot's session from `host`: its recorded VGA episode ingested (begin, observations,
  // end), then recall and frontier pruning on it and a rules query. Returns the
  // observations himmd acknowledged.
  int RobotSession(const Testbed& tb, const std::string& host, const std::string& recording,
                   const std::string& episode) {
    const std::vector<std::string> on = tb.On(host);
    const ProcessResult ingest =
        Call(on, {"--timeout", call_timeout_ms_, "--json", "ingest", "--no-progress", recording});
    EXPECT_EQ(ingest.exit_code, 0) << host << ": " << ingest.out << ingest.err;
    if (ingest.exit_code != 0) return 0;
    for (const std::vector<std::string>& call :
         {std::vector<std::string>{"recall", "--episode", episode, "--step", "1"},
          std::vector<std::string>{"frontiers", "prune", "--episode", episode, "--step", "1"},
          std::vector<std::string>{"rules", "query", "where is the refrigerator"}}) {
      std::vector<std::string> args = {"--timeout", call_timeout_ms_, "--json"};
      args.insert(args.end(), call.begin(), call.end());
      const ProcessResult r = Call(on, args);
      EXPECT_EQ(r.exit_code, 0) << host << " " << call.front() << ": " << r.out << r.err;
      EXPECT_TRUE(nlohmann::json::accept(r.out)) << r.out;
    }
    return nlohmann::json::parse(ingest.out).value("stored", 0);
  }

  // One himmctl run under `on`. Each is a new DDS participant that must discover himmd
  // first; over the lossy TCP link that has once taken more than the 60 s deadline on a
  // loaded CI machine, so with discovery_attempts_ > 1 a run that found no himmd (exit 3)
  // is started again, as a robot would, and says so. Other failures are not retried.
  ProcessResult Call(const std::vector<std::string>& on, const std::vector<std::string>& args) {
    ProcessResult r;
    for (int attempt = 1; attempt <= discovery_attempts_; ++attempt) {
      r = Himmctl(dds_, args, on);
      if (r.exit_code != 3) break;
      std::cerr << "himmctl " << args[3] << ": no himmd found (attempt " << attempt << ")\n";
    }
    return r;
  }

  // RobotSession of the recording tmp_/rec on robot1: all `steps` stored, its images
  // really crossed robot1's link; then himmd stops cleanly.
  void ExpectSessionAcrossTheLink(const Testbed& tb, Himmd& server, const std::string& episode,
                                  int steps) {
    const auto [rx_before, tx_before] = tb.Bytes("robot1");
    EXPECT_EQ(RobotSession(tb, "robot1", tmp_.file("rec"), episode), steps) << server.Log();
    const auto [rx_after, tx_after] = tb.Bytes("robot1");
    EXPECT_GE(tx_after - tx_before, ImageBytes(tmp_.file("rec")));
    EXPECT_GT(rx_after, rx_before);
    EXPECT_EQ(server.Stop(SIGTERM), 0) << server.Log();
  }

  // himm-steady-robot on `host`, ingesting `recording` into `episode` through outages; its
  // JSON lines go to `out`.
  void StartSteadyRobot(ChildProcess& robot, const Testbed& tb, const std::string& host,
                        const std::string& recording, const std::string& episode,
                        const std::string& out, std::vector<std::string> extra = {}) {
    std::vector<std::string> args = {
        recording,     "--episode-id", episode,       "--domain", std::to_string(dds_.domain),
        "--partition", dds_.partition, "--period-ms", "150",      "--call-timeout-ms",
        "2000",        "--give-up-s",  "120"};
    args.insert(args.end(), extra.begin(), extra.end());
    auto [program, all] = Wrapped(tb.On(host), STEADY_ROBOT_BIN, std::move(args));
    ASSERT_TRUE(robot.Start(program, all, out, out + ".err"));
  }

  // The start of an outage test: himmd (made with its arguments by the test) on the server
  // host, and himm-steady-robot on robot1 ingesting a 30-step recording into `episode`;
  // returns once 8 steps are acknowledged. The robot's lines go to out_.
  void StartMidEpisode(const Testbed& tb, Himmd& server, ChildProcess& robot,
                       const std::string& episode, std::vector<std::string> robot_extra = {}) {
    MakeEpisode(tmp_.file("rec"), {"--steps", "30", "--episode-id", episode, "--robot", "r1"});
    server.set_wrapper(tb.On("server"));
    server.Start();
    out_ = tmp_.file("robot.jsonl");
    StartSteadyRobot(robot, tb, "robot1", tmp_.file("rec"), episode, out_, std::move(robot_extra));
    ASSERT_TRUE(WaitAcks(out_, 8)) << ReadTextFile(out_ + ".err") << server.Log();
  }

  // The acknowledgements the robot printed so far.
  static std::vector<nlohmann::json> Acks(const std::string& out) {
    std::vector<nlohmann::json> acks;
    std::istringstream in(ReadTextFile(out));
    for (std::string line; std::getline(in, line);) {
      if (nlohmann::json::accept(line)) {
        nlohmann::json j = nlohmann::json::parse(line);
        if (j.contains("step")) acks.push_back(std::move(j));
      }
    }
    return acks;
  }

  // Waits until the robot acknowledged `n` observations (false after 60 s).
  static bool WaitAcks(const std::string& out, size_t n) {
    for (int i = 0; i < 600; ++i) {
      if (Acks(out).size() >= n) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    return false;
  }

  // After an outage: every step acknowledged exactly once, some of them only after failed
  // calls with clear codes, and himmd stores each step once — none lost, none twice.
  void ExpectNothingLostNothingTwice(const std::string& out, const Testbed& tb, size_t steps,
                                     const std::string& episode) {
    const std::vector<nlohmann::json> acks = Acks(out);
    std::set<uint32_t> acked;
    size_t retried = 0;
    for (const nlohmann::json& a : acks) {
      EXPECT_TRUE(acked.insert(a["step"].get<uint32_t>()).second) << "acknowledged twice: " << a;
      if (!a["errors"].empty()) ++retried;
      for (const auto& code : a["errors"]) {
        EXPECT_TRUE(code == "DEADLINE_EXCEEDED" || code == "UNAVAILABLE") << a;
      }
    }
    EXPECT_EQ(acked.size(), steps) << ReadTextFile(out) << ReadTextFile(out + ".err");
    EXPECT_GT(retried, 0u) << "no call failed: the outage did not reach the robot";
    double longest = 0;
    size_t failed_calls = 0;
    for (const nlohmann::json& a : acks) {
      longest = std::max(longest, a["waited_s"].get<double>());
      failed_calls += a["errors"].size();
    }
    std::cerr << "outage: " << failed_calls << " failed calls over " << retried
              << " steps, the longest step waited " << longest << " s\n";
    const ProcessResult show = Himmctl(
        dds_, {"--timeout", "20000", "--json", "episodes", "show", episode}, tb.On("robot1"));
    ASSERT_EQ(show.exit_code, 0) << show.out << show.err;
    const nlohmann::json e = nlohmann::json::parse(show.out);
    EXPECT_EQ(e["observation_count"], steps) << show.out;
    EXPECT_EQ(e["ended"], true) << show.out;
  }

  // A keystore of the fleet (one robot) at `keystore` and himmd on the server host under
  // its identity; nullptr when the keystore could not be made.
  std::unique_ptr<Himmd> StartSecuredHimmd(const Testbed& tb, const std::string& keystore) {
    const Status made =
        sim::MakeFleetKeystore(std::string(HIMM_KEYSTORE_TOOL), keystore, dds_.partition, 1);
    EXPECT_TRUE(made.ok()) << made.ToString();
    if (!made.ok()) return nullptr;
    wire::DdsOptions server_dds = dds_;
    server_dds.security = {true, keystore, sim::kServerEnclave, "Enforce"};
    auto server = std::make_unique<Himmd>(tmp_.file("himm.db"), server_dds);
    server->set_wrapper(tb.On("server"));
    server->Start();
    return server;
  }

  // The robot was authenticated and nothing it asked was denied; himmd stops cleanly.
  static void ExpectAuthenticatedAndStop(Himmd& server) {
    EXPECT_NE(server.Log().find("event=authenticated"), std::string::npos) << server.Log();
    EXPECT_EQ(server.Log().find("event=denied"), std::string::npos) << server.Log();
    EXPECT_EQ(server.Stop(SIGTERM), 0) << server.Log();
  }

  TempDir tmp_;
  wire::DdsOptions dds_;
  std::string out_;  // the steady robot's lines (StartMidEpisode)
  // The deadline of RobotSession's calls, discovery included, and how many times a call
  // that found no himmd is started again (Call).
  std::string call_timeout_ms_ = "20000";
  int discovery_attempts_ = 1;
};

// LAN: multicast discovery on the bridge, two robots at once, each on its own host.
TEST_F(TestbedTest, RobotsOnOtherHostsAreServedOverTheLan) {
  Testbed tb({"--robots", "2"});
  ASSERT_TRUE(tb.ok()) << tb.up().err;
  Himmd server(tmp_.file("himm.db"), dds_);
  server.set_wrapper(tb.On("server"));
  server.Start();

  std::vector<std::string> recordings;
  for (int r = 1; r <= 2; ++r) {
    recordings.push_back(tmp_.file("rec" + std::to_string(r)));
    MakeEpisode(recordings.back(),
                {"--steps", "6", "--width", "640", "--height", "480", "--rgb-noise", "6",
                 "--episode-id", "ep-r" + std::to_string(r), "--robot", "r" + std::to_string(r)});
  }
  const auto [rx_before, tx_before] = tb.Bytes("robot1");
  auto second = std::async(std::launch::async,
                           [&] { return RobotSession(tb, "robot2", recordings[1], "ep-r2"); });
  const int first = RobotSession(tb, "robot1", recordings[0], "ep-r1");
  EXPECT_EQ(first, 6);
  EXPECT_EQ(second.get(), 6);
  const auto [rx_after, tx_after] = tb.Bytes("robot1");

  // The images crossed robot1's link: its sent bytes grew by at least their size.
  EXPECT_GE(tx_after - tx_before, ImageBytes(recordings[0]))
      << "robot1 sent less than its images over its link; did traffic bypass it?";
  EXPECT_GT(rx_after, rx_before);

  const ProcessResult status =
      Himmctl(dds_, {"--timeout", "20000", "--json", "status"}, tb.On("robot1"));
  ASSERT_EQ(status.exit_code, 0) << status.err << server.Log();
  EXPECT_EQ(nlohmann::json::parse(status.out)["observations"], 12) << status.out;
  EXPECT_EQ(server.Stop(SIGTERM), 0) << server.Log();
}

// Discovery Server: the switch drops multicast, so robots find himmd only through a
// `fastdds discovery` server on its own host, named by himmd's config
// (dds.discovery_servers) and the robots' ROS_DISCOVERY_SERVER.
TEST_F(TestbedTest, RobotsFindHimmdThroughADiscoveryServerWithoutMulticast) {
  Testbed tb({"--robots", "1", "--no-multicast"});
  ASSERT_TRUE(tb.ok()) << tb.up().err;
  const std::string ds = tb.Address("ds") + ":11811";
  MakeEpisode(tmp_.file("rec"), {"--steps", "4", "--width", "640", "--height", "480",
                                 "--episode-id", "ep-ds", "--robot", "r1"});

  // Without the Discovery Server nothing is found: multicast discovery is really gone.
  Himmd lan(tmp_.file("lan.db"), dds_);
  lan.set_wrapper(tb.On("server"));
  lan.Start();
  const ProcessResult unseen = Himmctl(dds_, {"--timeout", "3000", "status"}, tb.On("robot1"));
  EXPECT_EQ(unseen.exit_code, 3) << unseen.out << unseen.err;
  EXPECT_EQ(lan.Stop(SIGTERM), 0);

  ChildProcess discovery;
  const std::string ds_log = tmp_.file("ds.log");
  auto [program, args] = Wrapped(tb.On("ds"), "/usr/bin/fast-discovery-server",
                                 {"-i", "0", "-l", tb.Address("ds"), "-p", "11811"});
  ASSERT_TRUE(discovery.Start(program, args, ds_log, ds_log));
  Himmd server(tmp_.file("himm.db"), dds_, {"--set", "dds.discovery_servers=[" + ds + "]"});
  server.set_wrapper(tb.On("server"));
  server.Start();

  ::setenv("ROS_DISCOVERY_SERVER", ds.c_str(), 1);
  const int stored = RobotSession(tb, "robot1", tmp_.file("rec"), "ep-ds");
  ::unsetenv("ROS_DISCOVERY_SERVER");
  EXPECT_EQ(stored, 4) << server.Log() << ReadTextFile(ds_log);
  EXPECT_EQ(server.Stop(SIGTERM), 0) << server.Log();
  discovery.Stop(SIGTERM);
}

// WAN: the TCP transport on a robot link limited to 10 Mbit/s that loses 1 % of its
// packets each way, no multicast: himmd listens on a TCP port, the robot connects to it.
// Every VGA observation arrives whole and is stored once.
TEST_F(TestbedTest, ARobotOnALossyRateLimitedWanLinkIsServedOverTcp) {
  Testbed tb({"--robots", "1", "--rate", "10mbit", "--loss", "1", "--no-multicast"});
  ASSERT_TRUE(tb.ok()) << tb.up().err;
  MakeEpisode(tmp_.file("rec"), {"--steps", "8", "--width", "640", "--height", "480", "--rgb-noise",
                                 "6", "--episode-id", "ep-wan", "--robot", "r1"});
  Himmd server(tmp_.file("himm.db"), dds_,
               {"--set", "dds.transport=tcp", "--set", "dds.tcp_port=7410"});
  server.set_wrapper(tb.On("server"));
  server.Start();
  dds_.transport = "tcp";
  dds_.initial_peers = {tb.Address("server") + ":7410"};
  // A new participant finds himmd over this link in 2-6 s on an idle machine; allow for a
  // loaded one (CI runs two tests at once).
  call_timeout_ms_ = "60000";
  discovery_attempts_ = 2;

  ExpectSessionAcrossTheLink(tb, server, "ep-wan", 8);
}

// WAN over UDP: the same lossy, rate-limited link with DDS's own reliability alone. With the
// lossy-link tuning on both ends (1400-byte datagrams, so a lost packet costs one fragment;
// 8 Mbit/s sending, below the link's rate) every VGA observation arrives and is stored
// once, and the calls after the images are answered as over TCP.
TEST_F(TestbedTest, ARobotOnALossyRateLimitedWanLinkIsServedOverTunedUdp) {
  Testbed tb({"--robots", "1", "--rate", "10mbit", "--loss", "1", "--no-multicast"});
  ASSERT_TRUE(tb.ok()) << tb.up().err;
  MakeEpisode(tmp_.file("rec"), {"--steps", "8", "--width", "640", "--height", "480", "--rgb-noise",
                                 "6", "--episode-id", "ep-udp", "--robot", "r1"});
  dds_.udp_max_message_bytes = 1400;
  dds_.max_bytes_per_second = 1'000'000;
  wire::DdsOptions server_dds = dds_;
  server_dds.initial_peers = {tb.Address("robot1")};
  Himmd server(tmp_.file("himm.db"), server_dds);
  server.set_wrapper(tb.On("server"));
  server.Start();
  dds_.initial_peers = {tb.Address("server")};
  call_timeout_ms_ = "60000";

  ExpectSessionAcrossTheLink(tb, server, "ep-udp", 8);
}

// DDS Security across hosts: himmd and the robot under their own identities of one
// keystore, on a lossy, rate-limited link (UDP, writers paced below the link's rate; the
// authentication handshake is not fragmented, so datagrams stay large); the robot's
// session works as in plain mode.
TEST_F(TestbedTest, ASecuredRobotIsServedAcrossHosts) {
  Testbed tb({"--robots", "1", "--rate", "10mbit", "--loss", "1"});
  ASSERT_TRUE(tb.ok()) << tb.up().err;
  dds_.max_bytes_per_second = 1'000'000;
  const std::string keystore = tmp_.file("keystore");
  std::unique_ptr<Himmd> secured = StartSecuredHimmd(tb, keystore);
  ASSERT_NE(secured, nullptr);
  Himmd& server = *secured;
  dds_.security = {true, keystore, sim::RobotEnclave(sim::RobotId(0)), "Enforce"};
  MakeEpisode(tmp_.file("rec"), {"--steps", "4", "--width", "640", "--height", "480",
                                 "--episode-id", "ep-secure", "--robot", sim::RobotId(0)});
  EXPECT_EQ(RobotSession(tb, "robot1", tmp_.file("rec"), "ep-secure"), 4) << server.Log();
  ExpectAuthenticatedAndStop(server);
}

// himm-recorder on a robot host: the robot's camera driver (himm-bag-play) on the robot's
// own domain, inside the host, and the recorder streaming its keyframes across the link to
// a himmd under DDS Security, with the robot's identity from the fleet's keystore.
TEST_F(TestbedTest, TheRecorderFeedsASecuredHimmdFromARobotHost) {
  Testbed tb({"--robots", "1"});
  ASSERT_TRUE(tb.ok()) << tb.up().err;
  const std::string keystore = tmp_.file("keystore");
  std::unique_ptr<Himmd> secured = StartSecuredHimmd(tb, keystore);
  ASSERT_NE(secured, nullptr);
  Himmd& server = *secured;

  const std::string bag = tmp_.file("rec.mcap");
  const Recording rec = MovingCamera("/camera/color/image_raw/compressed");
  WriteMcap(bag, rec.topics, rec.records, {});
  // The robot's topics stay on its host: their own domain, on its loopback.
  const int ros_domain = (dds_.domain + 1) % 233;
  const std::string robot = sim::RobotId(0);
  const std::string config = tmp_.file("recorder.yaml");
  std::ofstream(config) << "robot_id: " << robot << "\nenvironment_id: lab\n"
                        << "topics:\n  colour: /camera/color/image_raw/compressed\n"
                        << "ros:\n  domain: " << ros_domain
                        << "\n  interfaces: [127.0.0.1]\n  initial_peers: [127.0.0.1]\n"
                        << "himm:\n  domain: " << dds_.domain << "\n  partition: " << dds_.partition
                        << "\n  security:\n    enable: true\n    keystore: " << keystore
                        << "\n    enclave: " << sim::RobotEnclave(robot)
                        << "\n    strategy: Enforce\n";
  ChildProcess recorder;
  auto [program, args] = Wrapped(tb.On("robot1"), HIMM_RECORDER_BIN,
                                 {"--config", config, "--json", "--episode-id", "ep-recorded"});
  ASSERT_TRUE(recorder.Start(program, args, tmp_.file("recorder.out"), tmp_.file("recorder.err")));
  auto [play, play_args] = Wrapped(tb.On("robot1"), BAG_PLAY_BIN,
                                   {bag, "--domain", std::to_string(ros_domain), "--interface",
                                    "127.0.0.1", "--peer", "127.0.0.1"});
  const ProcessResult played = himm::Run(play, play_args, 120000);
  ASSERT_EQ(played.exit_code, 0) << played.err << ReadTextFile(tmp_.file("recorder.err"));
  std::this_thread::sleep_for(std::chrono::milliseconds(500));  // the held frames' wait
  EXPECT_EQ(recorder.Stop(SIGINT), 0) << ReadTextFile(tmp_.file("recorder.err")) << server.Log();
  const std::string out = ReadTextFile(tmp_.file("recorder.out"));
  ASSERT_TRUE(nlohmann::json::accept(out)) << out << ReadTextFile(tmp_.file("recorder.err"));
  const nlohmann::json summary = nlohmann::json::parse(out);
  EXPECT_EQ(summary["received"]["colour"], 20) << summary.dump(2);
  EXPECT_GE(summary["stored"].get<int>(), 4) << summary.dump(2);
  EXPECT_EQ(summary["unsent"], 0) << summary.dump(2);

  dds_.security = {true, keystore, sim::RobotEnclave(robot), "Enforce"};
  const ProcessResult show = Himmctl(
      dds_, {"--timeout", "20000", "--json", "episodes", "show", "ep-recorded"}, tb.On("robot1"));
  ASSERT_EQ(show.exit_code, 0) << show.out << show.err << server.Log();
  const nlohmann::json e = nlohmann::json::parse(show.out);
  EXPECT_EQ(e["observation_count"], summary["stored"]) << show.out;
  EXPECT_EQ(e["robot_id"], robot) << show.out;
  EXPECT_EQ(e["ended"], true) << show.out;
  ExpectAuthenticatedAndStop(server);
}

// Outage: himmd killed (-9) while the robot is mid-episode and started again 3 s later on
// the same database. The robot's calls fail during the outage and go on after it.
TEST_F(TestbedTest, AHimmdRestartMidEpisodeLosesNothingAndStoresNothingTwice) {
  Testbed tb({"--robots", "1"});
  ASSERT_TRUE(tb.ok()) << tb.up().err;
  Himmd server(tmp_.file("himm.db"), dds_);
  ChildProcess robot;
  ASSERT_NO_FATAL_FAILURE(StartMidEpisode(tb, server, robot, "ep-restart"));
  server.Stop(SIGKILL);
  std::this_thread::sleep_for(std::chrono::seconds(3));
  server.Start();
  EXPECT_EQ(robot.Wait(), 0) << ReadTextFile(out_ + ".err");
  ExpectNothingLostNothingTwice(out_, tb, 30, "ep-restart");
  EXPECT_EQ(server.Stop(SIGTERM), 0) << server.Log();
}

// Outage: the robot's link pulled for 30 s mid-episode, then plugged back in.
TEST_F(TestbedTest, ARobotsLinkDownFor30SecondsLosesNothingAndStoresNothingTwice) {
  Testbed tb({"--robots", "1"});
  ASSERT_TRUE(tb.ok()) << tb.up().err;
  Himmd server(tmp_.file("himm.db"), dds_);
  ChildProcess robot;
  ASSERT_NO_FATAL_FAILURE(StartMidEpisode(tb, server, robot, "ep-link"));
  ASSERT_TRUE(tb.SetLink("robot1", false));
  std::this_thread::sleep_for(std::chrono::seconds(30));
  const size_t during = Acks(out_).size();
  ASSERT_TRUE(tb.SetLink("robot1", true));
  EXPECT_EQ(robot.Wait(), 0) << ReadTextFile(out_ + ".err");
  EXPECT_LT(during, 30u) << "the robot finished although its link was down";
  ExpectNothingLostNothingTwice(out_, tb, 30, "ep-link");
  EXPECT_EQ(server.Stop(SIGTERM), 0) << server.Log();
}

// Outage: the Discovery Server killed mid-episode and started again 3 s later. Matched
// participants keep talking; a robot that starts afterwards discovers himmd again.
TEST_F(TestbedTest, ADiscoveryServerRestartLosesNothingAndStoresNothingTwice) {
  Testbed tb({"--robots", "1", "--no-multicast"});
  ASSERT_TRUE(tb.ok()) << tb.up().err;
  const std::string ds = tb.Address("ds") + ":11811";
  ChildProcess discovery;
  const std::string ds_log = tmp_.file("ds.log");
  auto [program, args] = Wrapped(tb.On("ds"), "/usr/bin/fast-discovery-server",
                                 {"-i", "0", "-l", tb.Address("ds"), "-p", "11811"});
  ASSERT_TRUE(discovery.Start(program, args, ds_log, ds_log, true));
  Himmd server(tmp_.file("himm.db"), dds_, {"--set", "dds.discovery_servers=[" + ds + "]"});
  ChildProcess robot;
  ASSERT_NO_FATAL_FAILURE(StartMidEpisode(tb, server, robot, "ep-ds", {"--discovery-server", ds}));
  discovery.Stop(SIGKILL);
  std::this_thread::sleep_for(std::chrono::seconds(3));
  ASSERT_TRUE(discovery.Start(program, args, ds_log, ds_log, true));
  EXPECT_EQ(robot.Wait(), 0) << ReadTextFile(out_ + ".err");
  EXPECT_EQ(Acks(out_).size(), 30u) << ReadTextFile(out_ + ".err");
  // Through the restarted server a new participant finds himmd again, once himmd noticed
  // that its server went away (the server's lease, 20 s by default) and announced itself to
  // the new one. That took 18-30 s here; a loaded CI machine under AddressSanitizer once took
  // longer than 64 s, so a new robot tries for up to 150 s and each try says how it ended.
  const auto restarted = std::chrono::steady_clock::now();
  const auto since = [&] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - restarted).count();
  };
  ProcessResult status;
  while (status.exit_code != 0 && since() < 150) {
    status = Himmctl(dds_, {"--discovery-server", ds, "--timeout", "8000", "--json", "status"},
                     tb.On("robot1"));
    if (status.exit_code != 0) {
      std::cerr << "after " << since() << " s: exit " << status.exit_code << ": " << status.err;
    }
  }
  ASSERT_EQ(status.exit_code, 0) << status.out << status.err << ReadTextFile(ds_log);
  EXPECT_EQ(nlohmann::json::parse(status.out)["observations"], 30) << status.out;
  std::cerr << "himmd found again through the restarted Discovery Server after " << since()
            << " s\n";
  EXPECT_EQ(server.Stop(SIGTERM), 0) << server.Log();
  discovery.Stop(SIGTERM);
}

// The fleet demo across hosts: himm-sim fleet --testbed puts himmd, the Discovery Server
// and every robot on their own hosts; with the same seed it prints the same tables and
// writes the same records as on loopback, over the LAN, a Discovery Server and TCP on the
// lossy, rate-limited WAN links.
TEST_F(TestbedTest, TheFleetDemoAcrossHostsPrintsTheLoopbackTables) {
  auto fleet = [&](const std::string& mode) {
    const std::string out = tmp_.file("fleet-" + (mode.empty() ? "loopback" : mode));
    ProcessResult r = RunSmallFleet(
        out, dds_,
        mode.empty() ? std::vector<std::string>{} : std::vector<std::string>{"--testbed", mode});
    EXPECT_EQ(r.exit_code, 0) << mode << ": " << r.out << r.err;
    // The tables: from the first one to the summary line, which has the run's seconds.
    const size_t from = r.out.find("Training houses");
    const size_t to = r.out.find("success and SPL:");
    return std::pair{from == std::string::npos || to == std::string::npos
                         ? std::string()
                         : r.out.substr(from, to - from),
                     ReadTextFile(out + "/results.jsonl")};
  };
  const auto loopback = fleet("");
  ASSERT_FALSE(loopback.first.empty());
  for (const char* mode : {"lan", "ds", "wan"}) {
    const auto across = fleet(mode);
    EXPECT_EQ(across.first, loopback.first) << mode;
    EXPECT_EQ(across.second, loopback.second) << mode;
  }
}

}  // namespace
}  // namespace testbed_test
}  // namespace himm::testing
