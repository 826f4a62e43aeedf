#include "recorder.h"

#include <spdlog/spdlog.h>
#include <unistd.h>

#include <chrono>
#include <ctime>
#include <deque>
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <future>
#include <map>
#include <optional>
#include <thread>

#include "himm/common/mutex.h"
#include "himm/wire/dds.h"
#include "himm/wire/raw_type.h"
#include "himm/wire/service_channel.h"
#include "ros2/diagnostic_msgsPubSubTypes.h"
#include "ros2/std_srvsPubSubTypes.h"

namespace himm::recorder {

namespace dds = eprosima::fastdds::dds;
using bridge::FeedRole;
using TriggerChannel =
    wire::rosrpc::Channel<std_srvs::srv::Trigger_Request, std_srvs::srv::Trigger_RequestPubSubType,
                          std_srvs::srv::Trigger_Response,
                          std_srvs::srv::Trigger_ResponsePubSubType>;
using ReturnCode_t = eprosima::fastrtps::types::ReturnCode_t;

namespace {

// The largest sample taken: an 8192 x 8192 rgba8 image and its header.
constexpr uint32_t kMaxSampleBytes = (8192u * 8192u * 4u) + 4096u;
// Observations kept for sending again while himmd does not answer; beyond, the oldest go.
constexpr size_t kMaxUnsent = 256;
// A failed send is tried again after this long.
constexpr int64_t kResendPauseNs = 1'000'000'000;

std::string UtcStamp(int64_t ns) {
  const std::time_t secs = static_cast<std::time_t>(ns / 1'000'000'000);
  std::tm tm{};
  gmtime_r(&secs, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y%m%dT%H%M%SZ", &tm);
  return buf;
}

bool Ready(const std::future<Result<IngestResult>>& f) {
  return f.wait_for(std::chrono::seconds(0)) == std::future_status::ready;
}

}  // namespace

dds::DataReaderQos TopicReaderQos(FeedRole role) {
  dds::DataReaderQos qos = dds::DATAREADER_QOS_DEFAULT;
  qos.history().kind = dds::KEEP_LAST_HISTORY_QOS;
  qos.durability().kind = dds::VOLATILE_DURABILITY_QOS;
  qos.reliability().kind = dds::BEST_EFFORT_RELIABILITY_QOS;
  qos.history().depth = 5;
  if (role == FeedRole::kTf) {
    qos.reliability().kind = dds::RELIABLE_RELIABILITY_QOS;
    qos.history().depth = 100;
  } else if (role == FeedRole::kTfStatic) {
    qos.reliability().kind = dds::RELIABLE_RELIABILITY_QOS;
    qos.durability().kind = dds::TRANSIENT_LOCAL_DURABILITY_QOS;
    qos.history().depth = 100;
  }
  qos.endpoint().history_memory_policy = eprosima::fastrtps::rtps::DYNAMIC_REUSABLE_MEMORY_MODE;
  return qos;
}

class Recorder::Impl {
 public:
  Impl(const bridge::FeedConfig& config, client::Client& himm, const Clock& clock)
      : config_(config), himm_(himm), clock_(clock), feed_(tf_, config.feed) {
    SetRecording(config.recorder.begin == "start");
  }

  ~Impl() {
    if (proposer_) proposer_->Stop();  // its sink queues for this
    for (auto& r : readers_) {
      if (r->reader != nullptr) r->reader->set_listener(nullptr);
    }
    for (auto& channel : services_) channel->Close();
    wire::DeleteParticipant(participant_);
  }

  Status Subscribe() {
    HIMM_ASSIGN_OR_RETURN(participant_,
                          wire::CreateParticipant(config_.ros, "himm-recorder", &watch_));
    subscriber_ = participant_->create_subscriber(dds::SUBSCRIBER_QOS_DEFAULT);
    publisher_ = participant_->create_publisher(dds::PUBLISHER_QOS_DEFAULT);
    if (subscriber_ == nullptr || publisher_ == nullptr) {
      return Status::Unavailable("DDS refused the recorder's subscriber or publisher");
    }
    const bridge::FeedTopics& t = config_.feed.topics;
    for (const std::string* name : {&t.colour, &t.depth, &t.camera_info, &t.depth_camera_info,
                                    &t.detections, &t.tf, &t.tf_static}) {
      if (name->empty()) continue;
      const FeedRole role = bridge::RoleOf(t, *name);
      if (role == FeedRole::kOther) continue;
      HIMM_RETURN_IF_ERROR(AddReader(*name, role));
    }
    if (config_.recorder.diagnostics_period_s > 0) {
      dds::TypeSupport type(new diagnostic_msgs::msg::DiagnosticArrayPubSubType());
      type.register_type(participant_);
      dds::Topic* topic = participant_->create_topic("rt/diagnostics", type.get_type_name(),
                                                     dds::TOPIC_QOS_DEFAULT);
      diagnostics_ = topic == nullptr ? nullptr
                                      : publisher_->create_datawriter(
                                            topic, wire::TopicWriterQos(config_.ros, 1));
      if (diagnostics_ == nullptr) return Status::Unavailable("DDS refused /diagnostics");
      char host[256] = {};
      gethostname(host, sizeof host - 1);
      hardware_id_ = host;
    }
    if (!config_.recorder.services.empty()) HIMM_RETURN_IF_ERROR(Serve());
    if (config_.regions.proposal.propose == "remote") {
      HIMM_ASSIGN_OR_RETURN(proposer_, server::RegionProposer::Make(config_.regions.chat,
                                                                    config_.regions.proposal, {}));
      proposer_->SetSink(
          [this](const server::ProposalJob& job, Result<std::vector<Region>> regions) {
            {
              MutexLock lock(mu_);
              proposed_.push_back({{job.episode_id, job.step}, std::move(regions)});
            }
            cv_.NotifyOne();
            return Status::Ok();
          });
      spdlog::info("event=proposing_regions source={}", proposer_->source());
    }
    return Status::Ok();
  }

  // The begin_episode and end_episode services (std_srvs/srv/Trigger): a call is queued for
  // Run's thread, which answers it.
  Status Serve() {
    side_.participant = participant_;
    side_.publisher = publisher_;
    side_.subscriber = subscriber_;
    side_.clock = &clock_;
    side_.rmw_cyclone = &watch_.writers;
    side_.reply_qos = wire::rosrpc::GatedReplyQos(config_.ros);
    side_.reply_wait_ms = config_.ros.reply_wait_ms;
    side_.prefix = config_.recorder.services + "/";
    for (const bool begin : {true, false}) {
      auto channel = std::make_unique<TriggerChannel>(
          begin ? "begin_episode" : "end_episode", side_, wire::CdrLimits{.max_bytes = 1024},
          [this, begin](auto /*sample*/, const Status& /*decoded*/, wire::rosrpc::Requester from) {
            {
              MutexLock lock(mu_);
              calls_.push_back({begin, std::move(from)});
            }
            cv_.NotifyOne();
          });
      HIMM_RETURN_IF_ERROR(channel->Create());
      spdlog::info("event=serving service={}{}", side_.prefix, channel->name());
      services_.push_back(std::move(channel));
    }
    return Status::Ok();
  }

  Status Run(const std::atomic<bool>& stop, int drain_ms) {
    int64_t next_diagnostics = clock_.MonotonicNs();
    last_frame_ns_ = clock_.MonotonicNs();
    while (!stop.load()) {
      std::deque<Message> batch;
      std::deque<Call> calls;
      std::deque<Proposed> proposed;
      {
        MutexLock lock(mu_);
        if (queue_.empty() && calls_.empty() && proposed_.empty()) {
          cv_.WaitFor(lock, std::chrono::milliseconds(20));
        }
        batch.swap(queue_);
        calls.swap(calls_);
        proposed.swap(proposed_);
      }
      const int64_t t0 = clock_.MonotonicNs();
      for (Message& m : batch) Take(std::move(m));
      for (Proposed& p : proposed) TakeProposal(std::move(p));
      for (Call& c : calls) Answer(c, drain_ms);
      const int64_t now = clock_.MonotonicNs();
      Release(now, false);
      const int64_t t1 = clock_.MonotonicNs();
      Send(now, false);
      const int64_t t2 = clock_.MonotonicNs();
      {
        MutexLock lock(stats_mu_);
        stats_.decode_ns += static_cast<uint64_t>(now - t0);
        stats_.pipeline_ns += static_cast<uint64_t>(t1 - now);
        stats_.send_ns += static_cast<uint64_t>(t2 - t1);
      }
      if (open_ && config_.recorder.idle_timeout_s > 0 && held_.empty() &&
          now - last_frame_ns_ > static_cast<int64_t>(config_.recorder.idle_timeout_s * 1e9)) {
        spdlog::info("event=idle episode={} idle_s={}", episode_.episode_id,
                     config_.recorder.idle_timeout_s);
        if (Status st = Finish(now + int64_t{drain_ms} * 1'000'000); !st.ok()) {
          spdlog::warn("event=episode_not_ended reason=\"{}\"", st.ToString());
        }
      }
      if (diagnostics_ != nullptr && now >= next_diagnostics) {
        PublishDiagnostics();
        next_diagnostics = now + static_cast<int64_t>(config_.recorder.diagnostics_period_s * 1e9);
      }
    }
    // Stopping: what was received goes through, what was made goes out, the episode ends.
    std::deque<Message> last;
    {
      MutexLock lock(mu_);
      last.swap(queue_);
      stopped_ = true;
    }
    for (Message& m : last) Take(std::move(m));
    const int64_t deadline = clock_.MonotonicNs() + int64_t{drain_ms} * 1'000'000;
    Release(clock_.MonotonicNs(), true);
    Status st = Finish(deadline);
    if (diagnostics_ != nullptr) PublishDiagnostics();
    return st;
  }

  void Wake() { cv_.NotifyAll(); }

  RecorderStats stats() const {
    MutexLock lock(stats_mu_);
    RecorderStats s = stats_;
    for (size_t r = 0; r < kRoles; ++r) s.received[r] = received_[r].load();
    s.busy = busy_.load();
    s.transforms = transforms_.load();
    s.take_ns = take_ns_.load();
    s.unreadable += refused_tf_.load();
    return s;
  }

 private:
  // One sample waiting for the feed's thread.
  struct Message {
    FeedRole role;
    size_t topic;  // index into the recorder's topics
    std::vector<uint8_t> data;
    int64_t arrived_ns;
  };

  // A keyframe, by episode and step.
  using StepKey = std::pair<std::string, uint32_t>;
  // The regions proposed for a keyframe, or why there are none.
  struct Proposed {
    StepKey step;
    Result<std::vector<Region>> regions;
  };

  // A call of begin_episode (`begin`) or end_episode, to be answered.
  struct Call {
    bool begin;
    wire::rosrpc::Requester from;
  };

  // Hears which remote writers speak rmw_cyclonedds's service layout.
  struct Watch final : dds::DomainParticipantListener {
    wire::rosrpc::RmwCycloneWriters writers;
    void on_publisher_discovery(dds::DomainParticipant* /*participant*/,
                                eprosima::fastrtps::rtps::WriterDiscoveryInfo&& info) override {
      writers.Discovered(info);
    }
  };

  // A frame holding for the transforms around its stamp.
  struct Held {
    bridge::CameraImage frame;
    int64_t arrived_ns;
  };

  struct Sending {
    Observation obs;
    std::future<Result<IngestResult>> reply;
  };

  // One topic's reader; its listener runs on DDS's threads.
  struct Reader final : dds::DataReaderListener {
    Impl* impl = nullptr;
    FeedRole role = FeedRole::kOther;
    size_t index = 0;
    std::string name;
    bool compressed = false;
    dds::DataReader* reader = nullptr;

    void on_data_available(dds::DataReader* r) override {
      const int64_t t0 = impl->clock_.MonotonicNs();
      std::vector<uint8_t> data;
      dds::SampleInfo info;
      while (r->take_next_sample(&data, &info) == ReturnCode_t::RETCODE_OK) {
        if (info.valid_data) impl->Arrived(*this, std::move(data));
        data = {};
      }
      impl->take_ns_ += static_cast<uint64_t>(impl->clock_.MonotonicNs() - t0);
    }
  };

  Status AddReader(const std::string& name, FeedRole role) {
    const std::string type_name = wire::RosDdsTypeName(bridge::LiveTypeOf(role, name));
    dds::TypeSupport type(new wire::RawSampleType(type_name, kMaxSampleBytes));
    type.register_type(participant_);
    dds::Topic* topic =
        participant_->create_topic(wire::RosTopicName(name), type_name, dds::TOPIC_QOS_DEFAULT);
    if (topic == nullptr) return Status::Unavailable("DDS refused topic " + name);
    const dds::DataReaderQos qos = TopicReaderQos(role);
    auto reader = std::make_unique<Reader>();
    reader->impl = this;
    reader->role = role;
    reader->index = readers_.size();
    reader->name = name;
    reader->compressed = bridge::LiveTypeOf(role, name) == bridge::ros_type::kCompressedImage;
    reader->reader = subscriber_->create_datareader(topic, qos, reader.get());
    if (reader->reader == nullptr) return Status::Unavailable("DDS refused a reader of " + name);
    spdlog::info("event=subscribed topic={} type={}", name, type_name);
    readers_.push_back(std::move(reader));
    return Status::Ok();
  }

  // On a DDS thread.
  void Arrived(const Reader& r, std::vector<uint8_t> data) {
    ++received_[static_cast<size_t>(r.role)];
    if (r.role == FeedRole::kTf || r.role == FeedRole::kTfStatic) {
      auto transforms = bridge::DecodeTfMessage(data);
      if (!transforms.ok()) {
        ++refused_tf_;
        Problem(r.name + ": " + transforms.status().message());
        return;
      }
      for (const bridge::StampedTransform& t : *transforms) {
        if (Status st = tf_.Add(t, r.role == FeedRole::kTfStatic); st.ok()) {
          ++transforms_;
        } else {
          ++refused_tf_;
          Problem(r.name + ": " + st.message());
        }
      }
      return;
    }
    {
      MutexLock lock(mu_);
      if (stopped_) return;
      if (queue_.size() >= config_.recorder.queue) {
        ++busy_;
        return;
      }
      queue_.push_back({r.role, r.index, std::move(data), clock_.MonotonicNs()});
    }
    cv_.NotifyOne();
  }

  // Logs a refused message: at most one line a second, saying how many were not logged in
  // between (a broken publisher would otherwise flood the log at its rate).
  void Problem(const std::string& what) {
    MutexLock lock(stats_mu_);
    const int64_t now = clock_.MonotonicNs();
    if (now - last_problem_ns_ < 1'000'000'000) {
      ++problems_unlogged_;
      return;
    }
    spdlog::warn("event=message_refused reason=\"{}\" not_logged_since={}", what,
                 problems_unlogged_);
    last_problem_ns_ = now;
    problems_unlogged_ = 0;
  }

  // On Run's thread from here on.
  void Take(Message m) {
    const Reader& r = *readers_[m.topic];
    if (!bridge::IsFrame(m.role)) {
      if (Status st = feed_.Take(m.role, r.name, m.data); !st.ok()) {
        {
          MutexLock lock(stats_mu_);
          ++stats_.unreadable;
        }
        Problem(st.message());
      }
      return;
    }
    last_frame_ns_ = m.arrived_ns;
    if (!recording_) {
      MutexLock lock(stats_mu_);
      ++stats_.not_recording;
      return;
    }
    auto frame =
        bridge::DecodeFrame(m.role, r.name, r.compressed, std::move(m.data), config_.feed.images);
    if (!frame.ok()) {
      feed_.CountUndecodable(frame.status());
      Problem(frame.status().message());
      return;
    }
    held_.push_back({std::move(*frame), m.arrived_ns});
  }

  // Whether the frame has what it waits for: its pose in the map frame, and for colour with a
  // detector configured, the detections of its stamp.
  bool Complete(const bridge::CameraImage& f) const {
    if (!tf_.Lookup(config_.feed.topics.map_frame, f.header.frame_id, f.header.stamp_ns).ok()) {
      return false;
    }
    if (f.depth || config_.feed.topics.detections.empty()) return true;
    return feed_.pipeline().HasDetections(f.header.stamp_ns);
  }

  // Frames go through in arrival order once complete or held hold_ms; `all` when stopping.
  void Release(int64_t now, bool all) {
    const int64_t hold = config_.recorder.hold_ms * 1'000'000;
    while (!held_.empty()) {
      Held& h = held_.front();
      const bool expired = now - h.arrived_ns >= hold || held_.size() > 4 * config_.recorder.queue;
      if (!all && !expired && !Complete(h.frame)) break;
      std::optional<Observation> obs = feed_.AddFrame(std::move(h.frame));
      held_.pop_front();
      if (obs) Queue(std::move(*obs));
    }
    MutexLock lock(stats_mu_);
    for (size_t d = 0; d < stats_.dropped.size(); ++d) {
      stats_.dropped[d] = feed_.pipeline().dropped(static_cast<bridge::DropReason>(d));
    }
    stats_.observations = feed_.pipeline().observations();
  }

  void Queue(Observation obs) {
    if (!open_) Open(obs.stamp_ns);
    obs.episode_id = episode_.episode_id;
    obs.step = next_step_++;
    last_stamp_ns_ = obs.stamp_ns;
    if (proposer_ && obs.regions.empty() && !obs.rgb.data.empty()) {
      if (proposer_->Offer({0, obs.episode_id, obs.step, obs.intrinsics, obs.rgb})) {
        awaiting_[{obs.episode_id, obs.step}] = clock_.MonotonicNs();
      } else {
        MutexLock lock(stats_mu_);
        ++stats_.regions_skipped;
      }
    }
    unsent_.push_back(std::move(obs));
    if (unsent_.size() > kMaxUnsent) {
      unsent_.pop_front();
      MutexLock lock(stats_mu_);
      ++stats_.lost;
    }
  }

  // A new episode for the observations from now on; himmd hears of it with the first send.
  void Open(int64_t stamp_ns) {
    ++episode_count_;
    episode_ = Episode{};
    std::string id = config_.recorder.episode_id;
    if (id.empty()) {
      id = config_.robot_id + "-" + UtcStamp(stamp_ns);
    } else if (episode_count_ > 1) {
      id += "-" + std::to_string(episode_count_);
    }
    episode_.episode_id = id;
    episode_.robot_id = config_.robot_id;
    episode_.environment_id = config_.environment_id;
    episode_.instruction = "recorded by himm-recorder";
    episode_.start_ns = stamp_ns;
    if (beginning_.valid()) beginning_.wait();  // the last episode's, long answered or failed
    beginning_ = {};
    open_ = true;
    begun_ = false;
    next_step_ = 0;
    spdlog::info("event=episode_open episode={}", id);
    MutexLock lock(stats_mu_);
    stats_.episodes = episode_count_;
    stats_.episode_id = id;
  }

  // Settles replies, then sends what waits while the window has room (`block`: waits for
  // the oldest reply when it has none).
  void Send(int64_t now, bool block) {
    while (!sending_.empty() && (Ready(sending_.front().reply) || block)) {
      Sending s = std::move(sending_.front());
      sending_.pop_front();
      Result<IngestResult> r = s.reply.get();
      MutexLock lock(stats_mu_);
      if (r.ok()) {
        (r->duplicate ? stats_.duplicates : stats_.stored)++;
        stats_.himmd = "ok";
      } else {
        ++stats_.send_failures;
        stats_.himmd = r.status().ToString();
        failed_.push_back(std::move(s.obs));
        resend_at_ns_ = now + kResendPauseNs;
      }
      if (block) break;
    }
    if (!failed_.empty() && sending_.empty() && now >= resend_at_ns_) {
      // Failed ones go first again, in step order.
      while (!failed_.empty()) {
        unsent_.push_front(std::move(failed_.back()));
        failed_.pop_back();
      }
    }
    if (!failed_.empty()) {
      UpdateUnsent();
      return;  // nothing overtakes a failed step
    }
    while (!unsent_.empty() && sending_.size() < config_.recorder.window) {
      if (!begun_ && !Begin()) break;
      Observation& obs = unsent_.front();
      if (!ProposalSettled(obs, now)) break;
      auto reply = himm_.IngestAsync(obs, {});
      sending_.push_back({std::move(obs), std::move(reply)});
      unsent_.pop_front();
    }
    UpdateUnsent();
  }

  // Answers a begin_episode or end_episode call. Begin opens an episode at once (himmd hears
  // of it now) and records; end sends what was received, ends the episode and stops
  // recording. An idle timeout ends an episode but not the recording: the next keyframe
  // opens another.
  void Answer(const Call& c, int drain_ms) {
    auto reply = std::make_shared<std_srvs::srv::Trigger_Response>();
    const auto answer = [&](bool success, std::string message) {
      spdlog::info("event={} success={} message=\"{}\"", c.begin ? "begin_episode" : "end_episode",
                   success, message);
      reply->success(success);
      reply->message(std::move(message));
    };
    if (c.begin && recording_) {
      answer(false,
             open_ ? "episode " + episode_.episode_id + " is being recorded; end_episode ends it"
                   : "recording already: the next keyframe opens an episode");
    } else if (c.begin) {
      SetRecording(true);
      Open(clock_.NowNs());
      Begin();
      answer(true, "episode " + episode_.episode_id + " begun");
    } else if (!recording_) {
      answer(false, "no episode is being recorded; begin_episode begins one");
    } else {
      SetRecording(false);
      Release(clock_.MonotonicNs(), true);
      if (!open_) {
        answer(true, "recording stopped; no episode was open");
      } else {
        const std::string id = episode_.episode_id;
        const uint32_t steps = next_step_;
        const Status st = Finish(clock_.MonotonicNs() + int64_t{drain_ms} * 1'000'000);
        answer(st.ok(),
               st.ok() ? "episode " + id + " ended with " + std::to_string(steps) + " keyframes"
                       : st.ToString());
      }
    }
    services_[c.begin ? 0 : 1]->Reply(c.from, reply);
  }

  void SetRecording(bool on) {
    recording_ = on;
    MutexLock lock(stats_mu_);
    stats_.recording = on;
  }

  // A proposal's regions into the keyframe waiting for them (gone keyframes: ignored). On
  // the robot they are the robot's own regions.
  void TakeProposal(Proposed p) {
    if (awaiting_.erase(p.step) == 0) return;
    MutexLock lock(stats_mu_);
    if (!p.regions.ok()) {
      ++stats_.regions_failed;
      return;
    }
    for (Observation& o : unsent_) {
      if (o.episode_id != p.step.first || o.step != p.step.second) continue;
      for (Region& r : *p.regions) r.source.clear();
      o.regions = std::move(*p.regions);
      ++stats_.regions_proposed;
      return;
    }
  }

  // Whether `obs` may go: no proposal awaited for it, or the wait is over (regions.wait_ms;
  // at once when the episode is ending), when it goes without.
  bool ProposalSettled(const Observation& obs, int64_t now) {
    auto it = awaiting_.find({obs.episode_id, obs.step});
    if (it == awaiting_.end()) return true;
    if (!ending_ && now - it->second < config_.regions.wait_ms * 1'000'000) return false;
    spdlog::info("event=regions_wait_over episode={} step={}", obs.episode_id, obs.step);
    awaiting_.erase(it);
    MutexLock lock(stats_mu_);
    ++stats_.regions_waited_out;
    return true;
  }

  // Whether himmd has the open episode. The call runs beside Run's thread (himmd may take
  // its deadline to answer, or not answer at all), which asks again until it has succeeded.
  bool Begin() {
    if (!beginning_.valid()) {
      beginning_ = std::async(std::launch::async,
                              [this, e = episode_] { return himm_.BeginEpisode(e, {}); });
    }
    if (beginning_.wait_for(std::chrono::seconds(0)) != std::future_status::ready) return false;
    auto begun = beginning_.get();
    if (!begun.ok()) {
      MutexLock lock(stats_mu_);
      ++stats_.send_failures;
      stats_.himmd = begun.status().WithContext("begin episode " + episode_.episode_id).ToString();
      return false;
    }
    begun_ = true;
    return true;
  }

  void UpdateUnsent() {
    MutexLock lock(stats_mu_);
    stats_.unsent = unsent_.size() + failed_.size();
  }

  // Sends everything of the open episode (until `deadline`) and ends it.
  Status Finish(int64_t deadline) {
    if (!open_) return Status::Ok();
    ending_ = true;  // keyframes waiting for regions go without
    struct Ended {
      bool& ending;
      ~Ended() { ending = false; }
    } ended_guard{ending_};
    while (clock_.MonotonicNs() < deadline &&
           (!unsent_.empty() || !failed_.empty() || !sending_.empty())) {
      const int64_t now = clock_.MonotonicNs();
      Send(now, false);
      if (!sending_.empty()) {
        sending_.front().reply.wait_for(std::chrono::milliseconds(20));
      } else if (!failed_.empty() || !unsent_.empty()) {
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
      }
    }
    for (Sending& s : sending_) s.reply.wait();
    Send(clock_.MonotonicNs(), false);
    open_ = false;
    const size_t left = unsent_.size() + failed_.size();
    if (left > 0) {
      Status st = Status::Unavailable(std::to_string(left) + " observations of episode " +
                                      episode_.episode_id +
                                      " were not acknowledged by himmd: " + stats().himmd);
      unsent_.clear();
      failed_.clear();
      UpdateUnsent();
      return st;
    }
    if (!begun_) return Status::Ok();
    auto ended = himm_.EndEpisode(episode_.episode_id, Outcome{}, last_stamp_ns_, {});
    spdlog::info("event=episode_end episode={} steps={}", episode_.episode_id, next_step_);
    MutexLock lock(stats_mu_);
    stats_.episode_id.clear();
    if (!ended.ok()) return ended.status().WithContext("end episode " + episode_.episode_id);
    return Status::Ok();
  }

  void PublishDiagnostics() {
    const RecorderStats s = stats();
    diagnostic_msgs::msg::DiagnosticArray array;
    const int64_t now = clock_.NowNs();
    array.header().stamp().sec(static_cast<int32_t>(now / 1'000'000'000));
    array.header().stamp().nanosec(static_cast<uint32_t>(now % 1'000'000'000));
    diagnostic_msgs::msg::DiagnosticStatus& d = array.status().emplace_back();
    const bool himmd_ok = s.himmd.empty() || s.himmd == "ok";
    d.level(himmd_ok ? 0 : 1);  // OK, WARN
    d.name("himm-recorder: feed");
    d.message(!himmd_ok               ? "himmd: " + s.himmd
              : !s.episode_id.empty() ? "recording"
              : s.recording           ? "waiting for frames"
                                      : "waiting for begin_episode");
    d.hardware_id(hardware_id_);
    auto add = [&](const std::string& key, const std::string& value) {
      diagnostic_msgs::msg::KeyValue& kv = d.values().emplace_back();
      kv.key(key);
      kv.value(value);
    };
    for (size_t r = 0; r < kRoles; ++r) {
      add("received " + std::string(bridge::ToString(static_cast<FeedRole>(r))),
          std::to_string(s.received[r]));
    }
    add("dropped busy", std::to_string(s.busy));
    add("dropped not_recording", std::to_string(s.not_recording));
    for (size_t r = 0; r < s.dropped.size(); ++r) {
      add("dropped " + std::string(bridge::ToString(static_cast<bridge::DropReason>(r))),
          std::to_string(s.dropped[r]));
    }
    add("unreadable", std::to_string(s.unreadable));
    add("observations", std::to_string(s.observations));
    add("stored", std::to_string(s.stored));
    add("duplicates", std::to_string(s.duplicates));
    add("unsent", std::to_string(s.unsent));
    add("lost", std::to_string(s.lost));
    add("regions proposed", std::to_string(s.regions_proposed));
    add("regions skipped", std::to_string(s.regions_skipped));
    add("regions failed", std::to_string(s.regions_failed));
    add("episode", s.episode_id);
    if (!diagnostics_->write(&array)) spdlog::warn("event=diagnostics_failed");
  }

  const bridge::FeedConfig config_;
  client::Client& himm_;
  const Clock& clock_;
  bridge::TransformBuffer tf_;  // thread-safe: DDS threads add, Run's thread looks up
  dds::DomainParticipant* participant_ = nullptr;
  dds::Subscriber* subscriber_ = nullptr;
  dds::Publisher* publisher_ = nullptr;
  dds::DataWriter* diagnostics_ = nullptr;
  std::string hardware_id_;
  std::vector<std::unique_ptr<Reader>> readers_;           // fixed once subscribed
  Watch watch_;                                            // the participant's listener
  wire::rosrpc::Side side_;                                // of the services
  std::vector<std::unique_ptr<TriggerChannel>> services_;  // begin_episode, end_episode

  std::array<std::atomic<uint64_t>, kRoles> received_{};
  std::atomic<uint64_t> busy_{0}, transforms_{0}, refused_tf_{0}, take_ns_{0};

  Mutex mu_;
  CondVar cv_;
  std::deque<Message> queue_ HIMM_GUARDED_BY(mu_);
  std::deque<Call> calls_ HIMM_GUARDED_BY(mu_);
  std::deque<Proposed> proposed_ HIMM_GUARDED_BY(mu_);
  bool stopped_ HIMM_GUARDED_BY(mu_) = false;

  mutable Mutex stats_mu_;
  RecorderStats stats_ HIMM_GUARDED_BY(stats_mu_);
  int64_t last_problem_ns_ HIMM_GUARDED_BY(stats_mu_) = INT64_MIN / 2;
  uint64_t problems_unlogged_ HIMM_GUARDED_BY(stats_mu_) = 0;

  // Run's thread only.
  bridge::CameraFeed feed_;
  std::deque<Held> held_;
  int64_t last_frame_ns_ = 0;
  bool open_ = false, begun_ = false;
  bool recording_ = false;
  Episode episode_;
  uint64_t episode_count_ = 0;
  uint32_t next_step_ = 0;
  int64_t last_stamp_ns_ = 0;
  std::deque<Observation> unsent_;  // made, not yet sent
  std::deque<Sending> sending_;     // sent, reply awaited
  std::deque<Observation> failed_;  // sent and failed, to be sent again
  int64_t resend_at_ns_ = 0;
  std::future<Result<BeginResult>> beginning_;        // a BeginEpisode under way
  std::unique_ptr<server::RegionProposer> proposer_;  // regions.propose: remote
  std::map<StepKey, int64_t> awaiting_;               // keyframes waiting for regions, since when
  bool ending_ = false;                               // Finish is sending what is left
};

Result<std::unique_ptr<Recorder>> Recorder::Create(const bridge::FeedConfig& config,
                                                   client::Client& himm, const Clock& clock) {
  if (config.environment_id.empty()) {
    return Status::InvalidArgument("environment_id is required: the episodes' environment");
  }
  auto impl = std::make_unique<Impl>(config, himm, clock);
  HIMM_RETURN_IF_ERROR(impl->Subscribe());
  return std::unique_ptr<Recorder>(new Recorder(std::move(impl)));
}

Recorder::Recorder(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Recorder::~Recorder() = default;

Status Recorder::Run(const std::atomic<bool>& stop, int drain_ms) {
  return impl_->Run(stop, drain_ms);
}
void Recorder::Wake() { impl_->Wake(); }
RecorderStats Recorder::stats() const { return impl_->stats(); }

}  // namespace himm::recorder
