#include "himm/bridge/episode_bag.h"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <opencv2/core.hpp>

#include <yaml-cpp/yaml.h>

#include "himm/bridge/bag.h"
#include "himm/bridge/ros_cdr.h"
#include "himm/bridge/ros_messages.h"
#include "himm/common/image_codec.h"
#include "himm/wire/ros_definition.h"
#include "himm/wire/ros_views.h"
#include "ros2/nav_msgsPubSubTypes.h"
#include "ros2/sensor_msgsPubSubTypes.h"
#include "ros2/visualization_msgsPubSubTypes.h"

namespace himm::bridge {

namespace {

class McapEpisodeBag final : public EpisodeBagWriter {
 public:
  // `directory`: the rosbag2 bag directory the file is in (its metadata.yaml is written at
  // the end), or empty for a lone file.
  McapEpisodeBag(std::unique_ptr<mcap::Writer> writer, EpisodeBagOptions options,
                 std::string directory, std::string file_name)
      : writer_(std::move(writer)),
        options_(std::move(options)),
        directory_(std::move(directory)),
        file_name_(std::move(file_name)) {}

  Status Start() {
    const FeedTopics& t = options_.topics;
    for (const auto& [topic, type] :
         std::initializer_list<std::pair<std::string, std::string_view>>{
             {t.colour, ros_type::kCompressedImage},
             {t.depth, ros_type::kImage},
             {t.camera_info, ros_type::kCameraInfo},
             {t.tf, ros_type::kTfMessage},
             {options_.map_topic, ros_type::kOccupancyGrid},
             {options_.path_topic, ros_type::kPath},
             {options_.objects_topic, ros_type::kMarkerArray}}) {
      HIMM_ASSIGN_OR_RETURN(std::string definition, wire::RosMessageDefinition(type));
      const uint16_t schema = writer_->AddSchema(std::string(type), "ros2msg", definition);
      channels_[topic] = writer_->AddChannel(topic, "cdr", schema, {{"offered_qos_profiles", ""}});
      topics_.push_back({topic, std::string(type), "cdr", 0, ""});  // by channel id - 1
    }
    return Status::Ok();
  }

  Status Add(const Observation& o) override {
    const FeedTopics& t = options_.topics;
    const int64_t ns = o.stamp_ns;
    if (ns < 0) return Status::InvalidArgument("observation stamped before 1970");
    // Calibration and pose first: a reader pairing the images has both when they come.
    sensor_msgs::msg::CameraInfo info;
    info.header(RosHeaderAt(ns, options_.camera_frame));
    const Intrinsics& k = o.intrinsics;
    info.width(k.width);
    info.height(k.height);
    info.distortion_model("plumb_bob");
    info.d({0, 0, 0, 0, 0});
    info.k({k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1});
    info.r({1, 0, 0, 0, 1, 0, 0, 0, 1});
    info.p({k.fx, 0, k.cx, 0, 0, k.fy, k.cy, 0, 0, 0, 1, 0});
    const std::vector<uint8_t> tf = EncodeTfMessage(
        {{t.map_frame, options_.camera_frame, ns, {o.pose.position, o.pose.orientation}}});
    if (o.rgb.encoding != ImageEncoding::kJpeg && o.rgb.encoding != ImageEncoding::kPng) {
      return Status::InvalidArgument("step " + std::to_string(o.step) + ": colour encoded as " +
                                     std::string(ToString(o.rgb.encoding)) + ", not JPEG or PNG");
    }
    sensor_msgs::msg::CompressedImage colour;
    colour.header(RosHeaderAt(ns, options_.camera_frame));
    colour.format(o.rgb.encoding == ImageEncoding::kJpeg ? "jpeg" : "png");
    colour.data(o.rgb.data);
    HIMM_ASSIGN_OR_RETURN(auto depth, DepthMsg(o));
    HIMM_RETURN_IF_ERROR(
        Put(t.camera_info, ns, SerializeRos<sensor_msgs::msg::CameraInfoPubSubType>(info)));
    HIMM_RETURN_IF_ERROR(Put(t.tf, ns, tf));
    HIMM_RETURN_IF_ERROR(
        Put(t.colour, ns, SerializeRos<sensor_msgs::msg::CompressedImagePubSubType>(colour)));
    HIMM_RETURN_IF_ERROR(Put(t.depth, ns, SerializeRos<sensor_msgs::msg::ImagePubSubType>(depth)));
    geometry_msgs::msg::PoseStamped stamped;
    stamped.header(RosHeaderAt(ns, t.map_frame));
    stamped.pose(wire::RosPose(o.pose));
    path_.poses().push_back(stamped);
    last_ns_ = std::max(last_ns_, ns);
    return Status::Ok();
  }

  Status Finish(const std::optional<MapView>& map,
                const std::vector<ObjectReport>& objects) override {
    const std::string& frame = options_.topics.map_frame;
    if (map) {
      HIMM_RETURN_IF_ERROR(
          Put(options_.map_topic, last_ns_, OccupancyGridCdr(*map, frame, last_ns_)));
    }
    path_.header(RosHeaderAt(last_ns_, frame));
    HIMM_RETURN_IF_ERROR(
        Put(options_.path_topic, last_ns_, SerializeRos<nav_msgs::msg::PathPubSubType>(path_)));
    HIMM_RETURN_IF_ERROR(
        Put(options_.objects_topic, last_ns_, MarkerArrayCdr(objects, frame, last_ns_)));
    HIMM_RETURN_IF_ERROR(writer_->Close());
    return directory_.empty() ? Status::Ok() : WriteMetadata();
  }

 private:
  Status Put(const std::string& topic, int64_t ns, const std::vector<uint8_t>& cdr) {
    if (cdr.empty()) return Status::Internal("a " + topic + " message could not be serialized");
    return writer_->Write(channels_.at(topic), static_cast<uint64_t>(ns), cdr);
  }

  // metadata.yaml as rosbag2 writes version 5 of it (Humble's; later distributions read it).
  Status WriteMetadata() const {
    const mcap::Writer::Stats written = writer_->stats();
    const uint64_t duration = written.last_ns - written.first_ns;
    YAML::Emitter out;
    out << YAML::BeginMap << YAML::Key << "rosbag2_bagfile_information" << YAML::Value
        << YAML::BeginMap;
    out << YAML::Key << "version" << YAML::Value << 5;
    out << YAML::Key << "storage_identifier" << YAML::Value << "mcap";
    out << YAML::Key << "duration" << YAML::Value << YAML::BeginMap << YAML::Key << "nanoseconds"
        << YAML::Value << duration << YAML::EndMap;
    out << YAML::Key << "starting_time" << YAML::Value << YAML::BeginMap << YAML::Key
        << "nanoseconds_since_epoch" << YAML::Value << written.first_ns << YAML::EndMap;
    out << YAML::Key << "message_count" << YAML::Value << written.messages;
    out << YAML::Key << "topics_with_message_count" << YAML::Value << YAML::BeginSeq;
    for (size_t i = 0; i < topics_.size(); ++i) {
      const BagTopic& t = topics_[i];
      out << YAML::BeginMap << YAML::Key << "topic_metadata" << YAML::Value << YAML::BeginMap;
      out << YAML::Key << "name" << YAML::Value << t.name;
      out << YAML::Key << "type" << YAML::Value << t.type;
      out << YAML::Key << "serialization_format" << YAML::Value << t.serialization_format;
      out << YAML::Key << "offered_qos_profiles" << YAML::Value << YAML::DoubleQuoted << "";
      out << YAML::EndMap << YAML::Key << "message_count" << YAML::Value
          << written.channel_messages[i] << YAML::EndMap;
    }
    out << YAML::EndSeq;
    out << YAML::Key << "compression_format" << YAML::Value << YAML::DoubleQuoted << "";
    out << YAML::Key << "compression_mode" << YAML::Value << YAML::DoubleQuoted << "";
    out << YAML::Key << "relative_file_paths" << YAML::Value << YAML::BeginSeq << file_name_
        << YAML::EndSeq;
    out << YAML::Key << "files" << YAML::Value << YAML::BeginSeq << YAML::BeginMap;
    out << YAML::Key << "path" << YAML::Value << file_name_;
    out << YAML::Key << "starting_time" << YAML::Value << YAML::BeginMap << YAML::Key
        << "nanoseconds_since_epoch" << YAML::Value << written.first_ns << YAML::EndMap;
    out << YAML::Key << "duration" << YAML::Value << YAML::BeginMap << YAML::Key << "nanoseconds"
        << YAML::Value << duration << YAML::EndMap;
    out << YAML::Key << "message_count" << YAML::Value << written.messages;
    out << YAML::EndMap << YAML::EndSeq << YAML::EndMap << YAML::EndMap;
    const std::string path = directory_ + "/metadata.yaml";
    std::ofstream file(path);
    file << out.c_str() << "\n";
    file.close();
    if (!file) return Status::Internal(path + " could not be written");
    return Status::Ok();
  }

  Result<sensor_msgs::msg::Image> DepthMsg(const Observation& o) const {
    sensor_msgs::msg::Image m;
    m.header(RosHeaderAt(o.stamp_ns, options_.camera_frame));
    m.width(o.intrinsics.width);
    m.height(o.intrinsics.height);
    const size_t pixels = size_t{o.intrinsics.width} * o.intrinsics.height;
    if (o.depth.encoding == ImageEncoding::kFloat32M) {
      if (o.depth.data.size() != pixels * 4) {
        return Status::InvalidArgument("step " + std::to_string(o.step) +
                                       ": f32_m depth of the wrong size");
      }
      m.encoding("32FC1");
      m.step(o.intrinsics.width * 4);
      m.data(o.depth.data);
      return m;
    }
    auto decoded = DecodeDepth(o.depth, static_cast<int>(o.intrinsics.width),
                               static_cast<int>(o.intrinsics.height));
    if (!decoded.ok()) return decoded.status().WithContext("step " + std::to_string(o.step));
    const cv::Mat& metres = *decoded;
    m.encoding("16UC1");
    m.step(o.intrinsics.width * 2);
    std::vector<uint8_t> data(pixels * 2);
    for (int y = 0; y < metres.rows; ++y) {
      const float* row = metres.ptr<float>(y);
      for (int x = 0; x < metres.cols; ++x) {
        const auto mm =
            static_cast<uint16_t>(std::lround(std::clamp(row[x] * 1000.0f, 0.0f, 65535.0f)));
        const size_t at = 2 * (static_cast<size_t>(y) * metres.cols + x);
        data[at] = static_cast<uint8_t>(mm & 0xFF);
        data[at + 1] = static_cast<uint8_t>(mm >> 8);
      }
    }
    m.data(std::move(data));
    return m;
  }

  std::unique_ptr<mcap::Writer> writer_;
  EpisodeBagOptions options_;
  std::string directory_, file_name_;
  std::map<std::string, uint16_t> channels_;
  std::vector<BagTopic> topics_;  // by channel id - 1
  nav_msgs::msg::Path path_;
  int64_t last_ns_ = 0;
};

}  // namespace

std::vector<uint8_t> OccupancyGridCdr(const MapView& map, const std::string& frame,
                                      int64_t stamp_ns) {
  auto grid = wire::ToOccupancyGrid(map, frame, stamp_ns);
  return SerializeRos<nav_msgs::msg::OccupancyGridPubSubType>(grid);
}

std::vector<uint8_t> MarkerArrayCdr(const std::vector<ObjectReport>& objects,
                                    const std::string& frame, int64_t stamp_ns) {
  auto array = wire::ToMarkerArray(objects, frame, stamp_ns);
  return SerializeRos<visualization_msgs::msg::MarkerArrayPubSubType>(array);
}

Result<std::unique_ptr<EpisodeBagWriter>> EpisodeBagWriter::Create(
    const std::string& path, const EpisodeBagOptions& options) {
  namespace fs = std::filesystem;
  std::string directory, file = path, name = fs::path(path).filename().string();
  if (!path.ends_with(".mcap")) {
    // A rosbag2 bag directory: absent or empty, holding <name>_0.mcap and metadata.yaml.
    std::error_code ec;
    if (fs::exists(path, ec) && !(fs::is_directory(path, ec) && fs::is_empty(path, ec))) {
      return Status::AlreadyExists(path + " exists and is no empty directory");
    }
    fs::create_directories(path, ec);
    if (ec) return Status::InvalidArgument(path + " cannot be created: " + ec.message());
    directory = path;
    name = fs::path(path).lexically_normal().filename().string();
    if (name.empty()) name = fs::path(path).lexically_normal().parent_path().filename().string();
    name += "_0.mcap";
    file = (fs::path(path) / name).string();
  }
  HIMM_ASSIGN_OR_RETURN(auto writer, mcap::Writer::Create(file, options.mcap));
  auto bag = std::make_unique<McapEpisodeBag>(std::move(writer), options, directory, name);
  HIMM_RETURN_IF_ERROR(bag->Start());
  return std::unique_ptr<EpisodeBagWriter>(std::move(bag));
}

}  // namespace himm::bridge
