// himm-fuzz-seeds DIR [ROS_DIR [MCAP_DIR]]: writes the seed corpus of fuzz_requests (given
// ROS_DIR, of fuzz_ros_messages; given MCAP_DIR, of fuzz_mcap): three well-formed random samples of
// each request, reply and action sample type (first byte: the type's index, as the target reads
// it), so that fuzzing starts from inputs that reach every field; and requests himmd accepts, which
// reach the target's read-back check: an episode, observations of it spanning 70 m (its map
// rendered at 32 pixels a cell was 28,672 x 30,720), rules, and the same with text that is not
// UTF-8 (ff fe in an instruction, in a rule), which poisoned reads.

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>

#include "../unit/test_util.h"
#include "cdr_samples.h"
#include "himm/bridge/mcap.h"
#include "himm/wire/actions.h"
#include "himm/wire/services.h"
#include "ros2/nav_msgsPubSubTypes.h"
#include "ros2/sensor_msgsPubSubTypes.h"
#include "ros2/tf2_msgsPubSubTypes.h"
#include "ros2/vision_msgsPubSubTypes.h"

namespace {

namespace wire = himm::wire;

void WriteSeed(const std::filesystem::path& file, const std::vector<uint8_t>& bytes) {
  std::ofstream out(file, std::ios::binary);
  out.write(reinterpret_cast<const char*>(bytes.data()),
            static_cast<std::streamsize>(bytes.size()));
}

// The target's index of Svc's request: twice its place in AllServices.
template <typename Svc>
uint8_t RequestIndex() {
  size_t at = 0, i = 0;
  std::apply([&](auto... s) { ((std::is_same_v<decltype(s), Svc> ? at = i++ : i++), ...); },
             wire::AllServices{});
  return static_cast<uint8_t>(2 * at);
}

// `query` as a request sample of Svc, named `name` in `dir`.
template <typename Svc>
void WriteRequest(const std::filesystem::path& dir, const std::string& name,
                  const typename Svc::Query& query) {
  static uint64_t request_id = 0;
  typename Svc::Request req;
  req.header().client_id("cl-seed");
  req.header().request_id(++request_id);
  Svc::Encode(query, &req);
  typename Svc::RequestType type;
  auto bytes = himm::testing::EncodeSample(type, req);
  bytes.insert(bytes.begin(), RequestIndex<Svc>());
  WriteSeed(dir / ("readback-" + name), bytes);
}

himm::Rule SeedRule(const std::string& when) {
  himm::Rule r;
  r.key = "check_ready_to_answer";
  r.form = himm::RuleForm::kSituationSuggestion;
  r.when = when;
  r.then = "check that the evidence answers exactly what is asked";
  r.question = "What color is the sofa?";
  return r;
}

void WriteAcceptedSeeds(const std::filesystem::path& dir) {
  using himm::testing::SampleEpisode;
  using himm::testing::SampleObservation;
  WriteRequest<wire::BeginEpisodeService>(dir, "0-begin", SampleEpisode("ep-seed"));
  for (uint32_t step = 0; step < 6; ++step) {
    himm::Observation o = SampleObservation("ep-seed", step);
    o.pose.position = {14.0 * step, step % 2 == 0 ? 0.0 : 40.0, 1.2};
    WriteRequest<wire::IngestObservationService>(dir, "1-ingest-" + std::to_string(step), o);
  }
  WriteRequest<wire::ImportRulesService>(dir, "2-rules", wire::Rules{SeedRule("ready to answer")});
  himm::Episode bad = SampleEpisode("ep-text");
  bad.instruction = "What \xff\xfe color?";
  WriteRequest<wire::BeginEpisodeService>(dir, "3-begin-not-utf8", bad);
  WriteRequest<wire::ImportRulesService>(dir, "3-rules-not-utf8",
                                         wire::Rules{SeedRule("see \xff\xfe sofa")});
  himm::EndEpisodeQuery end;
  end.episode_id = "ep-seed";
  end.outcome.answer = "red";
  WriteRequest<wire::EndEpisodeService>(dir, "4-end", end);
}

}  // namespace

// One standard message of each type that decodes: its ROS 2 type and its CDR.
using RosSample = std::pair<std::string, std::vector<uint8_t>>;

// The seeds of fuzz_mcap: the samples on one topic each, in files with uncompressed, LZ4
// and Zstandard chunks of a few messages, and one left unfinished.
void WriteMcapSeeds(const std::filesystem::path& dir, const std::vector<RosSample>& samples) {
  namespace mcap = himm::bridge::mcap;
  std::filesystem::create_directories(dir);
  const std::pair<const char*, mcap::Compression> files[] = {
      {"none", mcap::Compression::kNone},
      {"lz4", mcap::Compression::kLz4},
      {"zstd", mcap::Compression::kZstd},
      {"unfinished", mcap::Compression::kZstd}};
  for (const auto& [name, compression] : files) {
    auto writer = mcap::Writer::Create((dir / (std::string(name) + ".mcap")).string(),
                                       {.compression = compression, .chunk_bytes = 256});
    if (!writer.ok()) continue;
    std::vector<uint16_t> channels;
    for (const auto& [type, cdr] : samples) {
      const uint16_t schema = (*writer)->AddSchema(type, "ros2msg", "");
      channels.push_back((*writer)->AddChannel("/" + type, "cdr", schema));
    }
    for (size_t i = 0; i < samples.size(); ++i) {
      (void)(*writer)->Write(channels[i], 1'800'000'000'000'000'000 + i, samples[i].second);
    }
    if (std::string(name) != "unfinished") (void)(*writer)->Close();
  }
}

// The seeds of fuzz_ros_messages (first byte: the decoder, as the target reads it): three
// well-formed random samples of each standard type, and one sample of each that decodes.
int WriteRosSeeds(const std::filesystem::path& dir, const std::filesystem::path& mcap_dir) {
  std::filesystem::create_directories(dir);
  std::mt19937 rng(2);
  const char* types[] = {"sensor_msgs::msg::Image",      "sensor_msgs::msg::CompressedImage",
                         "sensor_msgs::msg::CameraInfo", "tf2_msgs::msg::TFMessage",
                         "nav_msgs::msg::Odometry",      "vision_msgs::msg::Detection2DArray"};
  for (uint8_t pick = 0; pick < 6; ++pick) {
    const auto* schema = himm::wire::FindCdrStruct(types[pick]);
    if (schema == nullptr) return 1;
    for (int k = 0; k < 3; ++k) {
      auto bytes = himm::testing::RandomCdr(*schema, rng, true, static_cast<uint32_t>(k));
      bytes.insert(bytes.begin(), pick);
      WriteSeed(dir / ("random-" + std::to_string(pick) + "-" + std::to_string(k)), bytes);
    }
  }
  std::vector<RosSample> samples;
  auto seed = [&](const std::string& name, uint8_t pick, auto type, auto msg) {
    auto bytes = himm::testing::EncodeSample(type, msg);
    std::string ros_type = type.getName();  // sensor_msgs::msg::dds_::Image_
    ros_type.replace(ros_type.find("::msg::dds_::"), 13, "/msg/");
    ros_type.pop_back();
    samples.emplace_back(ros_type, bytes);
    bytes.insert(bytes.begin(), pick);
    WriteSeed(dir / name, bytes);
  };
  sensor_msgs::msg::Image image;
  image.width(4);
  image.height(2);
  image.encoding("rgb8");
  image.step(14);
  image.data(std::vector<uint8_t>(28, 90));
  seed("image-rgb8", 0, sensor_msgs::msg::ImagePubSubType(), image);
  image.encoding("16UC1");
  image.step(8);
  image.data(std::vector<uint8_t>(16, 7));
  seed("image-16uc1", 0, sensor_msgs::msg::ImagePubSubType(), image);
  sensor_msgs::msg::CompressedImage compressed;
  compressed.format("16UC1; compressedDepth png");
  compressed.data(std::vector<uint8_t>(20, 0));
  seed("compressed-depth", 1, sensor_msgs::msg::CompressedImagePubSubType(), compressed);
  sensor_msgs::msg::CameraInfo info;
  info.width(640);
  info.height(480);
  info.k({600, 0, 320, 0, 600, 240, 0, 0, 1});
  seed("camera-info", 2, sensor_msgs::msg::CameraInfoPubSubType(), info);
  tf2_msgs::msg::TFMessage tf;
  geometry_msgs::msg::TransformStamped t;
  t.header().frame_id("map");
  t.header().stamp().sec(1800000000);
  t.child_frame_id("base_link");
  t.transform().rotation().w(1);
  tf.transforms().push_back(t);
  t.header().frame_id("base_link");
  t.child_frame_id("camera");
  tf.transforms().push_back(t);
  seed("tf", 3, tf2_msgs::msg::TFMessagePubSubType(), tf);
  nav_msgs::msg::Odometry odom;
  odom.header().frame_id("odom");
  odom.child_frame_id("base_link");
  odom.pose().pose().orientation().w(1);
  seed("odometry", 4, nav_msgs::msg::OdometryPubSubType(), odom);
  vision_msgs::msg::Detection2DArray found;
  found.header().frame_id("camera_color_optical_frame");
  vision_msgs::msg::Detection2D sofa;
  vision_msgs::msg::ObjectHypothesisWithPose h;
  h.hypothesis().class_id("sofa");
  h.hypothesis().score(0.9);
  sofa.results().push_back(h);
  sofa.bbox().size_x(40);
  sofa.bbox().size_y(20);
  found.detections().push_back(sofa);
  seed("detections", 5, vision_msgs::msg::Detection2DArrayPubSubType(), found);
  if (!mcap_dir.empty()) WriteMcapSeeds(mcap_dir, samples);
  return 0;
}

int main(int argc, char** argv) {
  if (argc < 2 || argc > 4) {
    std::fprintf(stderr, "usage: himm-fuzz-seeds DIR [ROS_DIR [MCAP_DIR]]\n");
    return 2;
  }
  if (argc >= 3 && WriteRosSeeds(argv[2], argc == 4 ? argv[3] : "") != 0) return 1;
  const std::filesystem::path dir = argv[1];
  std::filesystem::create_directories(dir);
  std::mt19937 rng(1);
  const auto types = himm::testing::AllServiceTypes();
  // AllServiceTypes lists the services' requests, then their replies, then each of the five
  // action samples for every action, then cancel request, reply and status;
  // fuzz_requests takes a service's request and reply together, and an action's five.
  constexpr size_t services = std::tuple_size_v<himm::wire::AllServices>;
  constexpr size_t actions = std::tuple_size_v<himm::wire::AllActions>;
  auto index = [&](size_t t) -> size_t {
    if (t < services) return 2 * t;
    if (t < 2 * services) return 2 * (t - services) + 1;
    const size_t u = t - 2 * services;
    if (u < 5 * actions) return 2 * services + 5 * (u % actions) + u / actions;
    return 2 * services + u;
  };
  for (size_t t = 0; t < types.size(); ++t) {
    const auto* schema = himm::wire::FindCdrStruct(types[t]->getName());
    if (schema == nullptr) return 1;
    const auto pick = static_cast<uint8_t>(index(t));
    for (int k = 0; k < 3; ++k) {
      auto bytes = himm::testing::RandomCdr(*schema, rng, true, static_cast<uint32_t>(k));
      bytes.insert(bytes.begin(), pick);
      WriteSeed(dir / (std::to_string(pick) + "-" + std::to_string(k)), bytes);
    }
  }
  WriteAcceptedSeeds(dir);
  return 0;
}
