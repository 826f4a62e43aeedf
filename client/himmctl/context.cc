#include <algorithm>
#include <iostream>

#include "command.h"
#include "himm/common/json_codec.h"

namespace himm::ctl {

int ExitCodeFor(const Status& status) {
  switch (status.code()) {
    case Code::kOk:
      return kExitOk;
    case Code::kUnavailable:
    case Code::kDeadlineExceeded:
      return kExitUnavailable;
    case Code::kNotFound:
      return kExitNotFound;
    case Code::kInvalidArgument:
      return kExitInvalid;
    case Code::kPermissionDenied:
      return kExitDenied;
    default:
      return kExitFailed;
  }
}

Result<client::Client*> Context::Client() {
  if (!client_) {
    client::ClientOptions o;
    o.dds.domain = options_.domain;
    o.dds.partition = options_.partition;
    o.dds.initial_peers = options_.peers;
    o.dds.interfaces = options_.interfaces;
    o.dds.discovery_servers = options_.discovery_servers;
    o.dds.transport = options_.transport;
    o.dds.udp_max_message_bytes = options_.udp_max_message_bytes;
    o.dds.max_bytes_per_second = options_.max_bytes_per_second;
    o.dds.security = options_.security;
    o.default_timeout_ms = options_.timeout_ms;
    HIMM_ASSIGN_OR_RETURN(client_, client::Client::Connect(o));
    HIMM_RETURN_IF_ERROR(client_->WaitForServer(options_.timeout_ms));
  }
  return client_.get();
}

int Context::Print(const nlohmann::json& j, const std::string& text) const {
  if (options_.json) {
    std::cout << DumpJson(j, 2) << "\n";
  } else {
    std::cout << text;
  }
  return kExitOk;
}

int Context::Fail(const Status& status) const {
  if (options_.json) {
    std::cout << DumpJson({{"error",
                            {{"code", CodeName(status.code())}, {"message", status.message()}}}},
                          2)
              << "\n";
  }
  std::cerr << "himmctl: " << status.ToString() << "\n";
  return ExitCodeFor(status);
}

void Context::WarnIfSeveralServers() const {
  if (!client_) return;
  const std::vector<client::ServerIdentity> seen = client_->ServersSeen();
  const uint64_t doubled = client_->stats().replies_from_other_servers;
  if (seen.size() < 2 && doubled == 0) return;
  std::cerr << "himmctl: warning: " << std::max<size_t>(seen.size(), 2)
            << " himmd answer on DDS domain " << options_.domain
            << (options_.partition.empty() ? "" : " partition '" + options_.partition + "'")
            << ", each with its own memory:";
  for (const client::ServerIdentity& s : seen) {
    std::cerr << " [host " << s.host << " pid " << s.pid << " database " << s.database << "]";
  }
  std::cerr << "; stop all but one, or give each its own domain or partition\n";
}

StopSignals::StopSignals() {
  sigemptyset(&set_);
  sigaddset(&set_, SIGINT);
  sigaddset(&set_, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &set_, nullptr);
}

bool StopSignals::Came(int wait_ms) {
  const timespec wait{wait_ms / 1000, static_cast<long>(wait_ms % 1000) * 1'000'000};
  return sigtimedwait(&set_, nullptr, &wait) > 0;
}

}  // namespace himm::ctl
