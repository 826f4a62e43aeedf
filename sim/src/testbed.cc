#include "himm/sim/testbed.h"

#include <unistd.h>

#include <cstdio>
#include <sstream>

namespace himm::sim {

std::optional<std::string> Testbed::Unavailable() {
  if (::geteuid() != 0) return "network namespaces need root";
  const char* ip = ::access("/usr/sbin/ip", X_OK) == 0 ? "/usr/sbin/ip" : "/sbin/ip";
  if (::access(ip, X_OK) != 0) return "iproute2 is not installed";
  // Root may still be refused namespaces (a container without CAP_SYS_ADMIN): try one.
  char probe[32];
  std::snprintf(probe, sizeof probe, "himm-probe-%d", static_cast<int>(::getpid()));
  const ProcessResult made = Run(ip, {"netns", "add", probe});
  if (made.exit_code != 0) return "this machine refuses network namespaces: " + made.err;
  Run(ip, {"netns", "delete", probe});
  return std::nullopt;
}

Testbed::Testbed(std::string tool, const std::vector<std::string>& options, char prefix)
    : tool_(std::move(tool)) {
  char name[16];
  std::snprintf(name, sizeof name, "%c%07x", prefix,
                static_cast<unsigned>(::getpid()) & 0xfffffffu);
  name_ = name;
  std::vector<std::string> args = {"up", name_};
  args.insert(args.end(), options.begin(), options.end());
  up_ = Script(args);
}

Testbed::~Testbed() { Script({"down", name_}); }

ProcessResult Testbed::Script(const std::vector<std::string>& args) const {
  std::vector<std::string> all = {tool_};
  all.insert(all.end(), args.begin(), args.end());
  return Run("/bin/bash", all);
}

std::vector<std::string> Testbed::On(const std::string& host) const {
  return {"/bin/bash", tool_, "exec", name_, host};
}

std::string Testbed::Address(const std::string& host) const {
  std::string out = Script({"address", name_, host}).out;
  while (!out.empty() && (out.back() == '\n' || out.back() == ' ')) out.pop_back();
  return out;
}

std::pair<uint64_t, uint64_t> Testbed::Bytes(const std::string& host) const {
  std::istringstream in(Script({"bytes", name_, host}).out);
  uint64_t rx = 0, tx = 0;
  in >> rx >> tx;
  return {rx, tx};
}

bool Testbed::SetLink(const std::string& host, bool up) const {
  return Script({"link", name_, host, up ? "up" : "down"}).exit_code == 0;
}

}  // namespace himm::sim
