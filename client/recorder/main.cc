// himm-recorder: a ROS 2 robot's camera, /tf and detections into himmd, with no code of the
// robot team's own (docs/ros2.md). One YAML file (himm/bridge/feed_config.h) says which
// topics, frames and keyframe policy; the command line can override the ids and himmd's
// domain. Runs until SIGINT or SIGTERM, then sends what it holds and ends the episode.
//
// Exit codes: 0 everything made was acknowledged by himmd; 1 some was not (the summary
// says how much); 2 bad command line or configuration; 3 DDS could not be set up.

#include <signal.h>
#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>
#include <atomic>
#include <iostream>
#include <nlohmann/json.hpp>
#include <thread>

#include "himm/common/clock.h"
#include "himm/common/logging.h"
#include "recorder.h"

namespace {

using himm::Status;
using nlohmann::json;

json Summary(const himm::recorder::RecorderStats& s) {
  json received = json::object();
  for (size_t r = 0; r < himm::recorder::kRoles; ++r) {
    received[std::string(himm::bridge::ToString(static_cast<himm::bridge::FeedRole>(r)))] =
        s.received[r];
  }
  json dropped = {{"busy", s.busy}, {"not_recording", s.not_recording}};
  for (size_t r = 0; r < s.dropped.size(); ++r) {
    dropped[std::string(himm::bridge::ToString(static_cast<himm::bridge::DropReason>(r)))] =
        s.dropped[r];
  }
  return {{"received", received},
          {"dropped", dropped},
          {"unreadable", s.unreadable},
          {"transforms", s.transforms},
          {"observations", s.observations},
          {"stored", s.stored},
          {"duplicates", s.duplicates},
          {"send_failures", s.send_failures},
          {"unsent", s.unsent},
          {"lost", s.lost},
          {"episodes", s.episodes},
          {"regions",
           {{"proposed", s.regions_proposed},
            {"skipped", s.regions_skipped},
            {"failed", s.regions_failed},
            {"waited_out", s.regions_waited_out}}},
          {"himmd", s.himmd},
          {"profile_ms",
           {{"take", static_cast<double>(s.take_ns) * 1e-6},
            {"decode", static_cast<double>(s.decode_ns) * 1e-6},
            {"pipeline", static_cast<double>(s.pipeline_ns) * 1e-6},
            {"send", static_cast<double>(s.send_ns) * 1e-6}}}};
}

}  // namespace

int main(int argc, char** argv) {
  // SIGINT and SIGTERM are taken by a thread of their own (sigwait), in no thread else.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  CLI::App app{"himm-recorder: stream a ROS 2 robot's camera, /tf and detections into himmd"};
  std::string config_file, robot, environment, episode_id, partition, transport, log_level = "info";
  int domain = -1, ros_domain = -1;
  double idle_timeout_s = -1;
  std::vector<std::string> peers, discovery_servers, ros_interfaces, ros_peers;
  bool json_out = false;
  app.add_option("--config", config_file, "The feed's YAML (docs/ros2.md): topics, frames, ids")
      ->check(CLI::ExistingFile);
  app.add_option("--robot", robot, "Robot id (over the config's robot_id)");
  app.add_option("--environment", environment, "Environment id (over environment_id)");
  app.add_option("--episode-id", episode_id, "Episode id (default: robot id and start time)");
  app.add_option("--idle-timeout", idle_timeout_s,
                 "End the episode after this many seconds without frames (0: never)");
  app.add_option("--ros-domain", ros_domain, "DDS domain of the robot's topics (ros.domain)")
      ->check(CLI::Range(0, 232));
  app.add_option("--ros-interface", ros_interfaces, "Interface for the robot's topics");
  app.add_option("--ros-peer", ros_peers, "Unicast discovery peer on the robot's domain");
  app.add_option("--domain", domain, "himmd's DDS domain (himm.domain)")->check(CLI::Range(0, 232));
  app.add_option("--partition", partition, "himmd's DDS partition (himm.partition)");
  app.add_option("--peer", peers, "himmd's unicast discovery peer, IP[:PORT] (himm.initial_peers)");
  app.add_option("--discovery-server", discovery_servers,
                 "Fast DDS Discovery Server of himmd's domain, IP[:PORT]");
  app.add_option("--transport", transport, "udp or tcp to himmd (himm.transport)");
  app.add_flag("--json", json_out, "Print the summary as JSON on stdout (logs go to stderr)");
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error");
  CLI11_PARSE(app, argc, argv);
  himm::LogToStderr("himm-recorder", log_level);

  himm::bridge::FeedConfig config;
  if (!config_file.empty()) {
    if (Status st = himm::bridge::ReadFeedConfig(config_file, &config); !st.ok()) {
      spdlog::error("event=bad_config reason=\"{}\"", st.ToString());
      return 2;
    }
  }
  if (!robot.empty()) config.robot_id = robot;
  if (!environment.empty()) config.environment_id = environment;
  if (!episode_id.empty()) config.recorder.episode_id = episode_id;
  if (idle_timeout_s >= 0) config.recorder.idle_timeout_s = idle_timeout_s;
  if (ros_domain >= 0) config.ros.domain = ros_domain;
  if (!ros_interfaces.empty()) config.ros.interfaces = ros_interfaces;
  if (!ros_peers.empty()) config.ros.initial_peers = ros_peers;
  if (domain >= 0) config.himm.domain = domain;
  if (!partition.empty()) config.himm.partition = partition;
  if (!peers.empty()) config.himm.initial_peers = peers;
  if (!discovery_servers.empty()) config.himm.discovery_servers = discovery_servers;
  if (!transport.empty()) config.himm.transport = transport;

  himm::client::ClientOptions options;
  options.dds = config.himm;
  options.ingest_window = config.recorder.window;
  auto client = himm::client::Client::Connect(options);
  if (!client.ok()) {
    spdlog::error("event=start_failed reason=\"{}\"", client.status().ToString());
    return 3;
  }
  // Before subscribing: samples that arrived while it waited would only be dropped.
  if (Status found = (*client)->WaitForServer(5000); !found.ok()) {
    spdlog::warn("event=himmd_not_found reason=\"{}\" action=\"keyframes wait until it answers\"",
                 found.ToString());
  }
  const himm::Clock& clock = himm::SystemClock();
  auto recorder = himm::recorder::Recorder::Create(config, **client, clock);
  if (!recorder.ok()) {
    spdlog::error("event=start_failed reason=\"{}\"", recorder.status().ToString());
    return recorder.status().code() == himm::Code::kInvalidArgument ? 2 : 3;
  }
  spdlog::info("event=recording robot={} environment={} ros_domain={} himm_domain={}",
               config.robot_id, config.environment_id, config.ros.domain, config.himm.domain);

  std::atomic<bool> stop{false};
  std::thread waiter([&] {
    int sig = 0;
    sigwait(&signals, &sig);
    spdlog::info("event=stopping signal={}", sig == SIGINT ? "SIGINT" : "SIGTERM");
    stop = true;
    (*recorder)->Wake();
  });
  const Status ran = (*recorder)->Run(stop);
  // The waiter returns only on a signal; one came (Run ends on nothing else).
  waiter.join();
  const himm::recorder::RecorderStats stats = (*recorder)->stats();
  if (!ran.ok()) spdlog::error("event=drain_failed reason=\"{}\"", ran.ToString());
  if (json_out) {
    std::cout << Summary(stats).dump(2) << "\n";
  } else {
    std::cout << "himm-recorder: " << stats.observations << " keyframes, " << stats.stored
              << " stored, " << stats.duplicates << " already stored, " << stats.unsent + stats.lost
              << " not acknowledged, in " << stats.episodes << " episodes\n";
  }
  return ran.ok() && stats.lost == 0 ? 0 : 1;
}
