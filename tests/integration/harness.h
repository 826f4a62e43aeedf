#pragma once

// Integration-test harness: himmd and himmctl as real processes, each test on its own DDS
// domain and partition, loopback only.

#include <sys/types.h>

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "../unit/test_util.h"
#include "himm/client/client.h"
#include "himm/common/child_process.h"
#include "himm/wire/dds.h"

namespace himm::testing {

// DDS options private to this test process: a domain derived from the pid, a random
// partition, loopback interface and unicast discovery on 127.0.0.1.
wire::DdsOptions IsolatedDds();
// The same as himmd/himmctl command-line arguments.
std::vector<std::string> DdsArgs(const wire::DdsOptions& dds, bool for_himmctl);

// A himmd child process.
class Himmd {
 public:
  Himmd(std::string db_path, wire::DdsOptions dds, std::vector<std::string> extra_args = {});

  // Runs himmd under `wrapper` from the next Start on, e.g. {"ip", "netns", "exec", NS}.
  void set_wrapper(std::vector<std::string> wrapper) { wrapper_ = std::move(wrapper); }
  void Start();
  // Sends `sig` and waits; returns the exit code, or 128 + signal when killed.
  int Stop(int sig) { return process_.Stop(sig); }
  // Waits for the process to exit by itself; returns as Stop does.
  int Wait() { return process_.Wait(); }
  // Waits at most `timeout_ms`; nullopt while it still runs.
  std::optional<int> WaitFor(int64_t timeout_ms) { return process_.WaitFor(timeout_ms); }
  bool running() const { return process_.running(); }
  pid_t pid() const { return process_.pid(); }
  const std::string& log_path() const { return log_path_; }
  std::string Log() const;

 private:
  std::string db_path_;
  wire::DdsOptions dds_;
  std::vector<std::string> extra_;
  std::vector<std::string> wrapper_;
  std::string log_path_;
  ChildProcess process_;
};
// Runs himmctl with the test's DDS arguments in front of `args`, under `wrapper` if given.
// A program's stdout as JSON (its --json output); a failure of the test naming both outputs
// when it is not.
nlohmann::json ParseJsonOutput(const ProcessResult& r);

ProcessResult Himmctl(const wire::DdsOptions& dds, const std::vector<std::string>& args,
                      const std::vector<std::string>& wrapper = {});
// Writes a synthetic recorded episode with himm-make-episode.
void MakeEpisode(const std::string& dir, const std::vector<std::string>& args = {});

// A client on the test's DDS options, waited until the server answers.
std::unique_ptr<client::Client> ConnectClient(const wire::DdsOptions& dds,
                                              client::ClientOptions options = {});

// A test with a himmd of its own (on tmp_/himm.db, the test's own DDS options) and a client
// connected to it; Ctl runs himmctl against it.
class ServedTest : public ::testing::Test {
 protected:
  void SetUp() override;
  ProcessResult Ctl(const std::vector<std::string>& args) const { return Himmctl(dds_, args); }

  TempDir tmp_;
  wire::DdsOptions dds_;
  std::unique_ptr<Himmd> server_;
  std::unique_ptr<client::Client> client_;
};

}  // namespace himm::testing
