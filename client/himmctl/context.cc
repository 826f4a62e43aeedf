#include <iostream>

#include "command.h"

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
    std::cout << j.dump(2) << "\n";
  } else {
    std::cout << text;
  }
  return kExitOk;
}

int Context::Fail(const Status& status) const {
  if (options_.json) {
    std::cout << nlohmann::json{{"error",
                                 {{"code", CodeName(status.code())},
                                  {"message", status.message()}}}}
                     .dump(2)
              << "\n";
  }
  std::cerr << "himmctl: " << status.ToString() << "\n";
  return ExitCodeFor(status);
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
