#include "himm/wire/dds_options.h"

#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <string_view>

namespace himm::wire {
namespace {

std::string Env(const char* name) {
  const char* v = std::getenv(name);
  return v == nullptr ? std::string() : std::string(v);
}

}  // namespace

int DdsOptions::DefaultDomain() {
  const std::string env = Env("ROS_DOMAIN_ID");
  if (env.empty()) return 0;
  char* end = nullptr;
  const long v = std::strtol(env.c_str(), &end, 10);
  return (end != nullptr && *end == '\0' && v >= 0 && v <= 232) ? static_cast<int>(v) : 0;
}

std::vector<std::string> DdsOptions::DiscoveryServersFromEnvironment() {
  const std::string env = Env("ROS_DISCOVERY_SERVER");
  std::vector<std::string> servers;
  if (env.empty()) return servers;
  size_t start = 0;
  while (true) {
    const size_t end = env.find(';', start);
    servers.push_back(env.substr(start, end == std::string::npos ? end : end - start));
    if (end == std::string::npos) break;
    start = end + 1;
  }
  while (!servers.empty() && servers.back().empty()) servers.pop_back();
  return servers;
}

SecurityOptions SecurityOptions::FromEnvironment() {
  SecurityOptions o;
  o.enable = Env("ROS_SECURITY_ENABLE") == "true";
  o.keystore = Env("ROS_SECURITY_KEYSTORE");
  o.enclave = Env("ROS_SECURITY_ENCLAVE");
  if (const std::string s = Env("ROS_SECURITY_STRATEGY"); !s.empty()) o.strategy = s;
  return o;
}

std::string SecurityOptions::EnclaveDir() const {
  std::string dir = keystore;
  while (dir.size() > 1 && dir.back() == '/') dir.pop_back();
  return dir + "/enclaves" + (enclave.empty() || enclave.front() == '/' ? "" : "/") + enclave;
}

namespace {

constexpr std::string_view kRobots = "robots/";

// A robot id as a partition and an enclave may carry it: one path part of the characters
// himm-keystore allows, none of them a partition wildcard.
bool IsRobotId(std::string_view id) {
  if (id.empty() || id == "." || id == "..") return false;
  return std::all_of(id.begin(), id.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) != 0 || c == '_' || c == '-' || c == '.';
  });
}

}  // namespace

std::string RobotPartition(std::string_view base, std::string_view robot_id) {
  std::string p(base);
  if (!p.empty()) p += '/';
  p += kRobots;
  p += robot_id;
  return p;
}

std::string RobotOfEnclave(std::string_view enclave) {
  const size_t at = enclave.rfind("/robots/");
  if (at == std::string_view::npos) return {};
  const std::string_view id = enclave.substr(at + 8);
  return IsRobotId(id) ? std::string(id) : std::string();
}

std::string RobotOfPartitions(std::string_view base, const std::vector<std::string>& partitions) {
  if (partitions.size() != 1) return {};
  const std::string prefix = RobotPartition(base, "");
  const std::string_view p = partitions.front();
  if (p.substr(0, prefix.size()) != prefix) return {};
  const std::string_view id = p.substr(prefix.size());
  return IsRobotId(id) ? std::string(id) : std::string();
}

std::vector<std::string> ClientPartitions(const DdsOptions& o) {
  if (o.security.enable) {
    if (std::string robot = RobotOfEnclave(o.security.enclave); !robot.empty()) {
      return {RobotPartition(o.partition, robot)};
    }
  }
  if (o.partition.empty()) return {};
  return {o.partition};
}

std::vector<std::string> ServerPartitions(const DdsOptions& o) {
  if (!o.security.enable) return ClientPartitions(o);
  // The empty name is the default partition: clients without one still match.
  return {o.partition, RobotPartition(o.partition, "*")};
}

}  // namespace himm::wire
