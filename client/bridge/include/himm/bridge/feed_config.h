#pragma once

// The YAML file that configures a ROS 2 robot's feed into himm, read by himm-recorder and by
// `himmctl import-bag --config` alike (docs/ros2.md, "The feed's configuration"):
//
//   robot_id: tb4-02                 # default ros2-robot
//   environment_id: flat-3           # required to store episodes
//   map_frame: map
//   topics: {colour, depth, camera_info, depth_camera_info, detections, tf, tf_static}
//   keyframes: {max_skew_ms, min_interval_s, max_interval_s, min_translation_m,
//               min_rotation_deg}
//   recorder: {episode_id, begin, services, idle_timeout_s, hold_ms, queue, window,
//              diagnostics_period_s}
//   regions: {propose, queue, max_regions, wait_ms, base_url, model, api_key_env, timeout_ms,
//             max_attempts, max_concurrency}   # himm-recorder: regions from a served VLM
//   ros: {domain, interfaces, initial_peers, discovery_servers, ...}   # the robot's topics
//   himm: {domain, partition, initial_peers, discovery_servers, transport, ...,
//          security: {enable, keystore, enclave, strategy}}   # how to reach himmd
//
// ros and himm take the fields of himmd.yaml's dds section (and himm its security section).
//
// Every key is optional; an unknown key is an error naming it.

#include <cstddef>
#include <cstdint>
#include <string>

#include "himm/bridge/camera_feed.h"
#include "himm/common/status.h"
#include "himm/server/region_proposer.h"
#include "himm/wire/dds_options.h"

namespace himm::bridge {

// How himm-recorder runs (docs/ros2.md, "himm-recorder").
struct RecorderSettings {
  // The episode's id. Default: "<robot_id>-<UTC start, YYYYmmddTHHMMSSZ>".
  std::string episode_id;
  // When the recorder records: "start", from its start, an episode opening with the first
  // keyframe (and again after an idle timeout ended the last one); "service", from a call
  // of its begin_episode service until one of end_episode. Default: start.
  std::string begin = "start";
  // Where its std_srvs/srv/Trigger services are: <services>/begin_episode, which opens an
  // episode at once and records until <services>/end_episode ends it; empty: none.
  // Default: /himm_recorder.
  std::string services = "/himm_recorder";
  // An episode ends after this long without a camera frame; 0 = never. Default: 60 s.
  double idle_timeout_s = 60;
  // How long a frame waits for the /tf (and detections) around its stamp before it goes
  // through the pipeline with what there is. Default: 300 ms.
  int64_t hold_ms = 300;
  // Messages waiting for the pipeline thread; when full, new frames are dropped (counted as
  // "busy"). Default: 64.
  size_t queue = 64;
  // Observations on their way to himmd at once. Default: 8.
  size_t window = 8;
  // How often /diagnostics is published; 0 = never. Default: 1 s.
  double diagnostics_period_s = 1;
};

// Regions proposed on the robot (docs/ros2.md, "Regions for robots without a detector"):
// himm-recorder asks a served vision-language model for the regions of each keyframe that
// has no detections, as himmd can, and sends them as the robot's own. A keyframe waits for
// its proposal at most wait_ms (then goes without); the ones after it wait behind it.
struct RobotRegions {
  server::RegionProposalOptions proposal;  // propose, queue, max_regions
  server::ChatEndpoint chat;               // base_url, model, api_key_env, timeout_ms, ...
  int64_t wait_ms = 30'000;
};

struct FeedConfig {
  std::string robot_id = "ros2-robot";
  std::string environment_id;
  FeedOptions feed;
  RecorderSettings recorder;
  RobotRegions regions;
  // Where the robot's topics are: its ROS_DOMAIN_ID (the default), no partition (ROS 2
  // uses none), its discovery.
  wire::DdsOptions ros;
  // How the recorder reaches himmd (its DDS domain, discovery, transport, security).
  wire::DdsOptions himm;
};

// Reads `file` over `config` (keys absent keep their values). INVALID_ARGUMENT naming the
// file and the key for an unreadable file, an unknown key or a value of the wrong kind.
Status ReadFeedConfig(const std::string& file, FeedConfig* config);

}  // namespace himm::bridge
