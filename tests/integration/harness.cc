#include "harness.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include "himm/common/clock.h"

namespace himm::testing {

wire::DdsOptions IsolatedDds() {
  wire::DdsOptions dds;
  dds.domain = 20 + static_cast<int>(getpid() % 200);
  dds.partition = RandomId("himm-test-");
  dds.interfaces = {"127.0.0.1"};
  dds.initial_peers = {"127.0.0.1"};
  dds.security = {};  // off unless the test turns it on, whatever the environment says
  return dds;
}

std::vector<std::string> DdsArgs(const wire::DdsOptions& dds, bool for_himmctl) {
  std::vector<std::string> a = {"--domain", std::to_string(dds.domain), "--partition",
                                dds.partition};
  const wire::SecurityOptions& sec = dds.security;
  const wire::DdsOptions defaults;
  if (for_himmctl) {
    if (dds.transport != "udp") a.insert(a.end(), {"--transport", dds.transport});
    for (const auto& i : dds.interfaces) a.insert(a.end(), {"--interface", i});
    for (const auto& p : dds.initial_peers) a.insert(a.end(), {"--peer", p});
    if (dds.udp_max_message_bytes != defaults.udp_max_message_bytes) {
      a.insert(a.end(), {"--udp-max-message-bytes", std::to_string(dds.udp_max_message_bytes)});
    }
    if (dds.max_bytes_per_second != 0) {
      a.insert(a.end(), {"--max-bytes-per-second", std::to_string(dds.max_bytes_per_second)});
    }
    if (sec.enable) {
      a.insert(a.end(), {"--secure", "--keystore", sec.keystore, "--enclave", sec.enclave});
    }
  } else {
    if (sec.enable) {
      a.insert(a.end(),
               {"--set", "security.enable=true", "--set", "security.keystore=" + sec.keystore,
                "--set", "security.enclave=" + sec.enclave});
    }
    std::string ifaces, peers;
    for (const auto& i : dds.interfaces) ifaces += (ifaces.empty() ? "" : ",") + i;
    for (const auto& p : dds.initial_peers) peers += (peers.empty() ? "" : ",") + p;
    a.insert(a.end(), {"--set", "dds.interfaces=[" + ifaces + "]", "--set",
                       "dds.initial_peers=[" + peers + "]"});
    if (dds.udp_max_message_bytes != defaults.udp_max_message_bytes) {
      a.insert(a.end(),
               {"--set", "dds.udp_max_message_bytes=" + std::to_string(dds.udp_max_message_bytes)});
    }
    if (dds.max_bytes_per_second != 0) {
      a.insert(a.end(),
               {"--set", "dds.max_bytes_per_second=" + std::to_string(dds.max_bytes_per_second)});
    }
  }
  return a;
}

Himmd::Himmd(std::string db_path, wire::DdsOptions dds, std::vector<std::string> extra_args)
    : db_path_(std::move(db_path)), dds_(std::move(dds)), extra_(std::move(extra_args)) {
  log_path_ = db_path_ + ".log";
}

void Himmd::Start() {
  std::vector<std::string> args = {"--db", db_path_};
  for (auto& a : DdsArgs(dds_, false)) args.push_back(a);
  for (auto& a : extra_) args.push_back(a);
  const auto [program, all] = Wrapped(wrapper_, HIMMD_BIN, std::move(args));
  // Appended to, so that restarts keep the earlier runs' lines.
  ASSERT_TRUE(process_.Start(program, all, log_path_, log_path_, true));
}

std::string Himmd::Log() const { return ReadTextFile(log_path_); }

ProcessResult Himmctl(const wire::DdsOptions& dds, const std::vector<std::string>& args,
                      const std::vector<std::string>& wrapper) {
  std::vector<std::string> all = DdsArgs(dds, true);
  all.insert(all.end(), args.begin(), args.end());
  const auto [program, wrapped] = Wrapped(wrapper, HIMMCTL_BIN, std::move(all));
  // No call of a test takes two minutes: one that hangs fails with what himmctl printed, not
  // with the test's timeout and nothing.
  return Run(program, wrapped, 120000);
}

void MakeEpisode(const std::string& dir, const std::vector<std::string>& args) {
  std::vector<std::string> all = {dir};
  all.insert(all.end(), args.begin(), args.end());
  const auto r = Run(MAKE_EPISODE_BIN, all);
  ASSERT_EQ(r.exit_code, 0) << r.err;
}

std::unique_ptr<client::Client> ConnectClient(const wire::DdsOptions& dds,
                                              client::ClientOptions options) {
  options.dds = dds;
  auto c = client::Client::Connect(options);
  EXPECT_TRUE(c.ok()) << c.status().ToString();
  if (!c.ok()) return nullptr;
  const Status up = (*c)->WaitForServer(10000);
  EXPECT_TRUE(up.ok()) << up.ToString();
  return std::move(c).value();
}

nlohmann::json ParseJsonOutput(const ProcessResult& r) {
  try {
    return nlohmann::json::parse(r.out);
  } catch (const nlohmann::json::exception&) {
    ADD_FAILURE() << "not JSON: " << r.out << "\n" << r.err;
    return {};
  }
}

void ServedTest::SetUp() {
  dds_ = IsolatedDds();
  server_ = std::make_unique<Himmd>(tmp_.file("himm.db"), dds_);
  server_->Start();
  client_ = ConnectClient(dds_);
  ASSERT_TRUE(client_) << server_->Log();
}

}  // namespace himm::testing
