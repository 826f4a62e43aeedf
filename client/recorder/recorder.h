#pragma once

// himm-recorder's core: a ROS 2 robot's standard topics on its own DDS domain, read as raw
// samples and turned into observations by the camera feed (himm/bridge/camera_feed.h), which
// stream to himmd through libhimm_client as episodes (docs/ros2.md, "himm-recorder").
//
// Threads: DDS delivers samples on its own threads; /tf and /tf_static go straight into the
// transform buffer there, everything else into a bounded queue (full: a frame is dropped as
// "busy"). Run's thread alone drives the feed: a frame waits up to hold_ms for the
// transforms (and detections) around its stamp, then goes through the pipeline; the
// observations go to himmd with `window` in flight, and one that failed is sent again, in
// order, until himmd has it (ingest is idempotent on episode and step).

#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "himm/bridge/feed_config.h"
#include "himm/client/client.h"
#include "himm/common/clock.h"
#include "himm/common/status.h"

namespace eprosima::fastdds::dds {
class DataReaderQos;
}  // namespace eprosima::fastdds::dds

namespace himm::recorder {

inline constexpr size_t kRoles = static_cast<size_t>(bridge::FeedRole::kOther);

struct RecorderStats {
  std::array<uint64_t, kRoles> received{};  // samples per role (FeedRole order)
  uint64_t busy = 0;                        // samples dropped on a full queue
  uint64_t not_recording = 0;               // frames dropped between end and begin_episode
  bool recording = false;                   // from the start or begin_episode to end_episode
  uint64_t unreadable = 0;                  // transforms, calibrations, detections refused
  uint64_t transforms = 0;                  // transforms the buffer took
  std::array<uint64_t, static_cast<size_t>(bridge::DropReason::kCount)> dropped{};
  uint64_t observations = 0;            // keyframes made
  uint64_t stored = 0, duplicates = 0;  // acknowledged by himmd: new, already stored
  uint64_t send_failures = 0;           // calls to himmd that failed (and were made again)
  uint64_t unsent = 0;                  // observations waiting to be sent again
  uint64_t lost = 0;                    // unsent ones dropped past the bound (never acknowledged)
  uint64_t episodes = 0;                // episodes begun
  // Keyframes without detections given regions by the served model (regions.propose);
  // skipped (its queue full), failed (no valid answer), sent without after regions.wait_ms.
  uint64_t regions_proposed = 0, regions_skipped = 0, regions_failed = 0, regions_waited_out = 0;
  std::string episode_id;  // the open one; empty when none
  std::string himmd;       // "ok", or the last failure talking to himmd
  // Where the time went, ns: taking samples off DDS (copying them, /tf decoded and
  // buffered), reading frames' headers, the pipeline (pairing, keyframe choice, the
  // keyframes' pixels decoded and encoded), handing observations to the client.
  uint64_t take_ns = 0, decode_ns = 0, pipeline_ns = 0, send_ns = 0;
};

// The QoS the recorder reads a topic of `role` with: best effort (it takes reliable and
// best-effort writers alike: SensorDataQoS, image_transport), volatile, 5 deep; /tf reliable,
// 100 deep, as tf2's listener; /tf_static reliable and transient local, to get the mount
// transforms published before the recorder came.
eprosima::fastdds::dds::DataReaderQos TopicReaderQos(bridge::FeedRole role);

class Recorder {
 public:
  // Subscribes to the topics of `config` on the robot's domain (config.ros), publishes
  // /diagnostics and serves <recorder.services>/begin_episode and end_episode there. `himm` and
  // `clock` must outlive the recorder. INVALID_ARGUMENT for settings it cannot run with,
  // UNAVAILABLE when DDS refuses.
  static Result<std::unique_ptr<Recorder>> Create(const bridge::FeedConfig& config,
                                                  client::Client& himm, const Clock& clock);
  ~Recorder();
  Recorder(const Recorder&) = delete;
  Recorder& operator=(const Recorder&) = delete;

  // Runs until `stop` is set (and Wake called), then sends what it holds (for at most
  // `drain_ms`) and ends the open episode. The first problem that ended the drain early.
  Status Run(const std::atomic<bool>& stop, int drain_ms = 10'000);
  // Wakes Run to look at `stop`. Async-signal-unsafe; call from a normal thread.
  void Wake();
  RecorderStats stats() const;

 private:
  class Impl;
  explicit Recorder(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace himm::recorder
