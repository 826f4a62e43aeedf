#include "himm/wire/dds_options.h"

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

}  // namespace himm::wire
