// himm-bench-recorder: himm-recorder's CPU on a live 30 fps VGA RGB-D stream, against a
// process that only takes the same samples off DDS (the floor every subscriber pays), in
// the same run.
//
// It writes the benchmarks' recording (vga_bag.h; raw bgr8 colour as a driver's image_raw,
// or JPEG with --colour jpeg) as an MCAP file, starts himmd, then plays the recording live
// with himm-bag-play twice: once to the floor process (`himm-bench-recorder sink`), once to
// himm-recorder storing its keyframes in himmd. Each subscriber's CPU time (user + system,
// /proc/PID/stat) over the play is divided by the play's wall time: the share of one core.
// The recorder's own profile (take, decode, pipeline, send) comes from its summary.
//
// Usage: himm-bench-recorder [--seconds S] [--colour raw|jpeg] [--workdir DIR] [--json]

#include <signal.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <atomic>
#include <cstdio>
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/subscriber/qos/DataReaderQos.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "bench_util.h"
#include "himm/bridge/camera_feed.h"
#include "himm/client/client.h"
#include "himm/common/child_process.h"
#include "himm/wire/raw_type.h"
#include "recorder.h"
#include "vga_bag.h"

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

[[noreturn]] void Die(const std::string& what) {
  std::fprintf(stderr, "himm-bench-recorder: %s\n", what.c_str());
  std::exit(1);
}

// User + system CPU seconds of process `pid` so far.
double CpuSeconds(pid_t pid) {
  std::istringstream in(himm::ReadTextFile("/proc/" + std::to_string(pid) + "/stat"));
  std::string field;
  // After "pid (comm)": utime and stime are fields 14 and 15 (1-based).
  std::getline(in, field, ')');
  for (int i = 3; i <= 13; ++i) in >> field;
  uint64_t utime = 0, stime = 0;
  in >> utime >> stime;
  return static_cast<double>(utime + stime) / static_cast<double>(sysconf(_SC_CLK_TCK));
}

// `himm-bench-recorder sink`: takes every sample of the recording's topics with the
// recorder's QoS and does nothing with them, until SIGTERM; prints how many it took.
int Sink(const himm::wire::DdsOptions& dds, const himm::bridge::FeedTopics& topics) {
  namespace fdds = eprosima::fastdds::dds;
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  auto participant = himm::wire::CreateParticipant(dds, "himm-bench-sink");
  if (!participant.ok()) Die(participant.status().ToString());
  fdds::Subscriber* sub = (*participant)->create_subscriber(fdds::SUBSCRIBER_QOS_DEFAULT);
  struct Counter final : fdds::DataReaderListener {
    std::atomic<uint64_t> taken{0};
    void on_data_available(fdds::DataReader* r) override {
      std::vector<uint8_t> data;
      fdds::SampleInfo info;
      while (r->take_next_sample(&data, &info) == ReturnCode_t::RETCODE_OK) ++taken;
    }
    using ReturnCode_t = eprosima::fastrtps::types::ReturnCode_t;
  } counter;
  for (const std::string* name :
       {&topics.colour, &topics.depth, &topics.camera_info, &topics.tf, &topics.tf_static}) {
    const himm::bridge::FeedRole role = himm::bridge::RoleOf(topics, *name);
    const std::string type = himm::wire::RosDdsTypeName(himm::bridge::LiveTypeOf(role, *name));
    fdds::TypeSupport support(new himm::wire::RawSampleType(type, UINT32_MAX));
    support.register_type(*participant);
    fdds::Topic* topic =
        (*participant)
            ->create_topic(himm::wire::RosTopicName(*name), type, fdds::TOPIC_QOS_DEFAULT);
    if (sub->create_datareader(topic, himm::recorder::TopicReaderQos(role), &counter) == nullptr) {
      Die("no reader of " + *name);
    }
  }
  int sig = 0;
  sigwait(&signals, &sig);
  std::printf("%s\n", json{{"taken", counter.taken.load()}}.dump().c_str());
  std::fflush(stdout);
  himm::wire::DeleteParticipant(*participant);
  return 0;
}

struct Measured {
  double cpu_s = 0, wall_s = 0;
  json out;  // what the subscriber printed
};

// Plays `bag` to the subscriber started by `start` (already subscribing) and measures it.
Measured PlayTo(himm::ChildProcess& subscriber, const std::string& out_file, const std::string& bag,
                const himm::wire::DdsOptions& dds, int stop_signal) {
  const double cpu0 = CpuSeconds(subscriber.pid());
  const int64_t t0 = himm::SystemClock().MonotonicNs();
  const himm::ProcessResult played =
      himm::Run(BAG_PLAY_BIN,
                {bag, "--domain", std::to_string(dds.domain), "--interface", "127.0.0.1", "--peer",
                 "127.0.0.1", "--namespace", "/bench"},
                600000);
  if (played.exit_code != 0) Die("himm-bag-play: " + played.err);
  std::this_thread::sleep_for(std::chrono::milliseconds(500));  // the last frames' hold
  Measured m;
  m.wall_s = himm::bench::Seconds(himm::SystemClock().MonotonicNs() - t0);
  m.cpu_s = CpuSeconds(subscriber.pid()) - cpu0;
  if (const int rc = subscriber.Stop(stop_signal); rc != 0) {
    Die("the subscriber exited with " + std::to_string(rc) + ": " +
        himm::ReadTextFile(out_file + ".err"));
  }
  const std::string text = himm::ReadTextFile(out_file);
  if (!json::accept(text)) Die("the subscriber printed no summary: " + text);
  m.out = json::parse(text);
  return m;
}

himm::bridge::FeedTopics BenchTopics(const std::string& colour) {
  himm::bridge::FeedTopics t;
  t.colour = "/bench" + colour;
  t.depth = "/bench" + t.depth;
  t.camera_info = "/bench" + t.camera_info;
  t.depth_camera_info.clear();
  t.tf = "/bench/tf";
  t.tf_static = "/bench/tf_static";
  return t;
}

// The recorder's YAML for the bench's topics, both DDS sides on loopback.
std::string WriteRecorderConfig(const std::string& workdir, const himm::bridge::FeedTopics& topics,
                                const himm::wire::DdsOptions& dds) {
  const std::string config = workdir + "/recorder.yaml";
  const std::string loopback = "\n  interfaces: [127.0.0.1]\n  initial_peers: [127.0.0.1]\n";
  std::ofstream(config) << "robot_id: bench\nenvironment_id: bench\n"
                        << "topics:\n  colour: " << topics.colour << "\n  depth: " << topics.depth
                        << "\n  camera_info: " << topics.camera_info
                        << "\n  depth_camera_info: \"\"\n  tf: " << topics.tf
                        << "\n  tf_static: " << topics.tf_static << "\n"
                        << "ros:\n  domain: " << dds.domain << loopback
                        << "himm:\n  domain: " << dds.domain << "\n  partition: " << dds.partition
                        << loopback;
  return config;
}

// Each subscriber's share of a core, the recorder's over the floor's, and its summary.
void Report(double seconds, const std::string& colour, int frames, const Measured& base,
            const Measured& rec_run, bool json_out) {
  const double floor_core = base.cpu_s / base.wall_s;
  const double recorder_core = rec_run.cpu_s / rec_run.wall_s;
  const double ratio = floor_core > 0 ? recorder_core / floor_core : 0;
  const json& r = rec_run.out;
  if (json_out) {
    const json j = {{"seconds", seconds},
                    {"colour", colour},
                    {"frames", frames},
                    {"floor_core_share", floor_core},
                    {"floor_taken", base.out["taken"]},
                    {"recorder_core_share", recorder_core},
                    {"recorder_over_floor", ratio},
                    {"received", r["received"]},
                    {"dropped", r["dropped"]},
                    {"stored", r["stored"]},
                    {"profile_ms", r["profile_ms"]}};
    std::printf("%s\n", j.dump(2).c_str());
    return;
  }
  std::printf(
      "%.0f s of 30 fps VGA RGB-D (%s colour), %d frames\n"
      "take the samples alone   %5.1f %% of a core (the floor)\n"
      "himm-recorder            %5.1f %% of a core = %.2f x the floor; %d keyframes stored, "
      "%d colour frames received\n"
      "  profile (ms): %s\n",
      seconds, colour.c_str(), frames, 100 * floor_core, 100 * recorder_core, ratio,
      r["stored"].get<int>(), r["received"]["colour"].get<int>(), r["profile_ms"].dump().c_str());
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app(
      "himm-bench-recorder: himm-recorder's CPU at 30 fps VGA, against taking the "
      "samples alone");
  double seconds = 20;
  std::string workdir = "/tmp/himm-bench-recorder", colour = "raw";
  bool json_out = false;
  app.add_option("--seconds", seconds, "Length of the stream")->check(CLI::Range(2.0, 600.0));
  app.add_option("--colour", colour, "raw (bgr8 Image) or jpeg (CompressedImage)")
      ->check(CLI::IsMember({"raw", "jpeg"}));
  app.add_option("--workdir", workdir, "Where the bag and the database go");
  app.add_flag("--json", json_out, "JSON alone on stdout");
  auto* sink_cmd = app.add_subcommand("sink", "(internal) the floor subscriber")->group("");
  int sink_domain = 0;
  sink_cmd->add_option("--domain", sink_domain);
  sink_cmd->add_option("--colour-topic", colour);
  CLI11_PARSE(app, argc, argv);

  himm::wire::DdsOptions dds;
  dds.interfaces = {"127.0.0.1"};
  dds.initial_peers = {"127.0.0.1"};
  dds.discovery_servers.clear();
  dds.security = {};
  if (*sink_cmd) {
    dds.domain = sink_domain;
    return Sink(dds, BenchTopics(colour));
  }
  dds.domain = 150 + static_cast<int>(getpid() % 50);
  dds.partition = "himm-bench-recorder-" + std::to_string(getpid());
  fs::remove_all(workdir);
  fs::create_directories(workdir);
  const std::string bag = workdir + "/vga.mcap";
  std::fprintf(stderr, "writing a %.0f s 30 fps VGA RGB-D recording (%s colour) ...\n", seconds,
               colour.c_str());
  himm::bench::VgaRecording rec;
  {
    auto sink = himm::bench::McapBag(bag, himm::bridge::mcap::Compression::kNone);
    rec = himm::bench::WriteVgaRecording(*sink, seconds, colour == "raw");
  }
  const himm::bridge::FeedTopics topics = BenchTopics(rec.colour_topic);

  // himmd, running through both plays so that both run beside the same load.
  himm::ChildProcess server;
  const std::string log = workdir + "/himmd.log";
  // At the lowest priority: himmd stands in for the server host, whose CPU is not the
  // robot's; at its normal priority its ingest work takes the core the recorder's DDS
  // receive thread needs, and frames are lost in the socket before the recorder sees them.
  auto [program, args] = himm::Wrapped({"/usr/bin/nice", "-n", "19"}, HIMMD_BIN,
                                       himm::bench::HimmdArgs(workdir + "/himm.db", dds));
  if (!server.Start(program, args, log, log)) {
    Die("cannot start himmd");
  }
  {
    himm::client::ClientOptions co;
    co.dds = dds;
    auto client = himm::client::Client::Connect(co);
    if (!client.ok() || !(*client)->WaitForServer(60000).ok()) Die("himmd does not answer");
  }
  // The floor: a subscriber that only takes the samples.
  himm::ChildProcess floor;
  const std::string floor_out = workdir + "/sink.json";
  if (!floor.Start(
          himm::SelfPath(argv[0]),
          {"sink", "--domain", std::to_string(dds.domain), "--colour-topic", rec.colour_topic},
          floor_out, floor_out + ".err")) {
    Die("cannot start the floor subscriber");
  }
  std::fprintf(stderr, "playing to the floor subscriber ...\n");
  const Measured base = PlayTo(floor, floor_out, bag, dds, SIGTERM);

  // The recorder streaming into himmd.
  const std::string config = WriteRecorderConfig(workdir, topics, dds);
  himm::ChildProcess recorder;
  const std::string recorder_out = workdir + "/recorder.json";
  if (!recorder.Start(HIMM_RECORDER_BIN, {"--config", config, "--json", "--log-level", "warn"},
                      recorder_out, recorder_out + ".err")) {
    Die("cannot start himm-recorder");
  }
  std::this_thread::sleep_for(std::chrono::seconds(1));  // subscribed
  std::fprintf(stderr, "playing to himm-recorder ...\n");
  const Measured rec_run = PlayTo(recorder, recorder_out, bag, dds, SIGINT);
  server.Stop(SIGTERM);

  Report(seconds, colour, 2 * rec.frames, base, rec_run, json_out);
  return 0;
}
