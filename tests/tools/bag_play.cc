// himm-bag-play: a "camera driver" for the recorder's tests. Publishes a bag's topics (db3 or
// MCAP, read by himm's own readers) live on DDS under their ROS 2 names, types and the QoS a
// driver and tf2 use — best-effort sensor data, reliable /tf, reliable transient-local
// /tf_static — at the recording's pace (times --rate), under --namespace so that tests
// running at once do not hear each other. It waits for a reader on each camera topic before
// it starts, can stop the camera for a while mid-bag (--pause-at, --pause-for: /tf goes on),
// and prints one JSON line of what it published.

#include <CLI/CLI.hpp>
#include <chrono>
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <thread>

#include "himm/bridge/bag.h"
#include "himm/bridge/ros_messages.h"
#include "himm/common/logging.h"
#include "himm/wire/dds.h"
#include "himm/wire/raw_type.h"

namespace {

namespace fdds = eprosima::fastdds::dds;
using ReturnCode_t = eprosima::fastrtps::types::ReturnCode_t;
using himm::bridge::BagTopic;

bool IsTf(const BagTopic& t) { return t.type == himm::bridge::ros_type::kTfMessage; }
bool IsStatic(const BagTopic& t) { return IsTf(t) && t.name.ends_with("tf_static"); }
bool IsCamera(const BagTopic& t) {
  return t.type == himm::bridge::ros_type::kImage ||
         t.type == himm::bridge::ros_type::kCompressedImage;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"himm-bag-play: publish a bag's topics live as a ROS 2 robot would"};
  std::string bag_path, ns;
  himm::wire::DdsOptions options;
  options.discovery_servers.clear();
  double rate = 1, pause_at_s = -1, pause_for_s = 0, wait_s = 20;
  app.add_option("BAG", bag_path, "Bag directory, .db3 or .mcap")->required();
  app.add_option("--domain", options.domain, "DDS domain")->check(CLI::Range(0, 232));
  app.add_option("--interface", options.interfaces, "Network interface (address)");
  app.add_option("--peer", options.initial_peers, "Unicast discovery peer");
  app.add_option("--namespace", ns, "Put every topic under this namespace (/robot7)");
  app.add_option("--rate", rate, "Play this many times faster than recorded")
      ->check(CLI::PositiveNumber);
  app.add_option("--pause-at", pause_at_s, "Stop the camera topics this many seconds in");
  app.add_option("--pause-for", pause_for_s, "... for this many seconds (transforms go on)");
  app.add_option("--wait", wait_s, "Seconds to wait for a reader of each camera topic");
  CLI11_PARSE(app, argc, argv);
  himm::LogToStderr("himm-bag-play", "warn");

  auto bag = himm::bridge::OpenBag(bag_path);
  if (!bag.ok()) {
    std::cerr << "himm-bag-play: " << bag.status().ToString() << "\n";
    return 2;
  }
  auto participant = himm::wire::CreateParticipant(options, "himm-bag-play");
  if (!participant.ok()) {
    std::cerr << "himm-bag-play: " << participant.status().ToString() << "\n";
    return 3;
  }
  fdds::Publisher* publisher = (*participant)->create_publisher(fdds::PUBLISHER_QOS_DEFAULT);
  std::vector<fdds::DataWriter*> writers;
  for (const BagTopic& t : (*bag)->topics()) {
    const std::string type_name = himm::wire::RosDdsTypeName(t.type);
    fdds::TypeSupport type(new himm::wire::RawSampleType(type_name, UINT32_MAX));
    type.register_type(*participant);
    fdds::Topic* topic = (*participant)
                             ->create_topic(himm::wire::RosTopicName(ns + t.name), type_name,
                                            fdds::TOPIC_QOS_DEFAULT);
    fdds::DataWriterQos qos = fdds::DATAWRITER_QOS_DEFAULT;
    qos.history().kind = fdds::KEEP_LAST_HISTORY_QOS;
    qos.history().depth = 5;
    qos.reliability().kind = fdds::BEST_EFFORT_RELIABILITY_QOS;
    if (IsTf(t)) {
      qos.reliability().kind = fdds::RELIABLE_RELIABILITY_QOS;
      qos.history().depth = 100;
    }
    if (IsStatic(t)) {
      qos.durability().kind = fdds::TRANSIENT_LOCAL_DURABILITY_QOS;
      qos.history().depth = 1;
    }
    qos.publish_mode().kind = fdds::ASYNCHRONOUS_PUBLISH_MODE;  // image-sized samples
    qos.endpoint().history_memory_policy = eprosima::fastrtps::rtps::DYNAMIC_REUSABLE_MEMORY_MODE;
    writers.push_back(topic == nullptr ? nullptr : publisher->create_datawriter(topic, qos));
    if (writers.back() == nullptr) {
      std::cerr << "himm-bag-play: DDS refused a writer of " << t.name << "\n";
      return 3;
    }
  }
  // Best-effort samples to no reader are gone: wait for the recorder's.
  const auto until = std::chrono::steady_clock::now() +
                     std::chrono::milliseconds(static_cast<int64_t>(wait_s * 1000));
  for (size_t i = 0; i < writers.size(); ++i) {
    if (!IsCamera((*bag)->topics()[i])) continue;
    fdds::PublicationMatchedStatus matched;
    while (writers[i]->get_publication_matched_status(matched) == ReturnCode_t::RETCODE_OK &&
           matched.current_count == 0 && std::chrono::steady_clock::now() < until) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    if (matched.current_count == 0) {
      std::cerr << "himm-bag-play: no reader of " << ns + (*bag)->topics()[i].name << " within "
                << wait_s << " s\n";
      return 4;
    }
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(200));  // the readers' side matches too

  std::map<std::string, uint64_t> published;
  uint64_t paused = 0;
  himm::bridge::BagMessage m;
  int64_t first_ns = -1;
  const auto start = std::chrono::steady_clock::now();
  while (true) {
    auto more = (*bag)->Next(&m);
    if (!more.ok()) {
      std::cerr << "himm-bag-play: " << more.status().ToString() << "\n";
      return 2;
    }
    if (!*more) break;
    if (first_ns < 0) first_ns = m.stamp_ns;
    const double at_s = static_cast<double>(m.stamp_ns - first_ns) * 1e-9;
    std::this_thread::sleep_until(start + std::chrono::nanoseconds(static_cast<int64_t>(
                                              static_cast<double>(m.stamp_ns - first_ns) / rate)));
    const BagTopic& t = (*bag)->topics()[m.topic];
    if (IsCamera(t) && pause_at_s >= 0 && at_s >= pause_at_s && at_s < pause_at_s + pause_for_s) {
      ++paused;
      continue;
    }
    if (writers[m.topic]->write(&m.data)) ++published[ns + t.name];
  }
  // Let the last samples leave (asynchronous writers) before the participant goes.
  for (fdds::DataWriter* w : writers) {
    if (w->get_qos().reliability().kind == fdds::RELIABLE_RELIABILITY_QOS) {
      w->wait_for_acknowledgments(eprosima::fastrtps::Duration_t(5, 0));
    }
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  std::cout << nlohmann::json{{"published", published}, {"paused", paused}}.dump() << "\n";
  himm::wire::DeleteParticipant(*participant);
  return 0;
}
