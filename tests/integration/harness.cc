#include "harness.h"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "himm/common/clock.h"

namespace himm::testing {

namespace {

std::string ReadAll(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

int DecodeWaitStatus(int status) {
  if (WIFEXITED(status)) return WEXITSTATUS(status);
  if (WIFSIGNALED(status)) return 128 + WTERMSIG(status);
  return -1;
}

// Starts `program`; its stdout and stderr go to the files (appended to when `append`).
pid_t Spawn(const std::string& program, const std::vector<std::string>& args,
            const std::string& out_path, const std::string& err_path, bool append = false) {
  const pid_t pid = fork();
  if (pid == 0) {
    const int mode = O_WRONLY | O_CREAT | (append ? O_APPEND : O_TRUNC);
    const int out = ::open(out_path.c_str(), mode, 0644);
    const int err = out_path == err_path ? out : ::open(err_path.c_str(), mode, 0644);
    dup2(out, STDOUT_FILENO);
    dup2(err, STDERR_FILENO);
    std::vector<char*> argv;
    argv.push_back(const_cast<char*>(program.c_str()));
    for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    execv(program.c_str(), argv.data());
    _exit(127);
  }
  return pid;
}

}  // namespace

wire::DdsOptions IsolatedDds() {
  wire::DdsOptions dds;
  dds.domain = 20 + static_cast<int>(getpid() % 200);
  dds.partition = RandomId("himm-test-");
  dds.interfaces = {"127.0.0.1"};
  dds.initial_peers = {"127.0.0.1"};
  return dds;
}

std::vector<std::string> DdsArgs(const wire::DdsOptions& dds, bool for_himmctl) {
  std::vector<std::string> a = {"--domain", std::to_string(dds.domain), "--partition",
                                dds.partition};
  if (for_himmctl) {
    for (const auto& i : dds.interfaces) a.insert(a.end(), {"--interface", i});
    for (const auto& p : dds.initial_peers) a.insert(a.end(), {"--peer", p});
  } else {
    std::string ifaces, peers;
    for (const auto& i : dds.interfaces) ifaces += (ifaces.empty() ? "" : ",") + i;
    for (const auto& p : dds.initial_peers) peers += (peers.empty() ? "" : ",") + p;
    a.insert(a.end(), {"--set", "dds.interfaces=[" + ifaces + "]", "--set",
                       "dds.initial_peers=[" + peers + "]"});
  }
  return a;
}

Himmd::Himmd(std::string db_path, wire::DdsOptions dds, std::vector<std::string> extra_args)
    : db_path_(std::move(db_path)), dds_(std::move(dds)), extra_(std::move(extra_args)) {
  log_path_ = db_path_ + ".log";
}

Himmd::~Himmd() {
  if (pid_ > 0) Stop(SIGKILL);
}

void Himmd::Start() {
  std::vector<std::string> args = {"--db", db_path_};
  for (auto& a : DdsArgs(dds_, false)) args.push_back(a);
  for (auto& a : extra_) args.push_back(a);
  // Appended to, so that restarts keep the earlier runs' lines.
  pid_ = Spawn(HIMMD_BIN, args, log_path_, log_path_, true);
  ASSERT_GT(pid_, 0);
}

int Himmd::Stop(int sig) {
  if (pid_ <= 0) return -1;
  kill(pid_, sig);
  return Wait();
}

int Himmd::Wait() {
  int status = 0;
  waitpid(pid_, &status, 0);
  pid_ = -1;
  return DecodeWaitStatus(status);
}

std::string Himmd::Log() const { return ReadAll(log_path_); }

ProcessResult Run(const std::string& program, const std::vector<std::string>& args) {
  const std::string base =
      (std::filesystem::temp_directory_path() / RandomId("himm-proc-")).string();
  const pid_t pid = Spawn(program, args, base + ".out", base + ".err");
  int status = 0;
  waitpid(pid, &status, 0);
  ProcessResult r{DecodeWaitStatus(status), ReadAll(base + ".out"), ReadAll(base + ".err")};
  std::filesystem::remove(base + ".out");
  std::filesystem::remove(base + ".err");
  return r;
}

ProcessResult Himmctl(const wire::DdsOptions& dds, const std::vector<std::string>& args) {
  std::vector<std::string> all = DdsArgs(dds, true);
  all.insert(all.end(), args.begin(), args.end());
  return Run(HIMMCTL_BIN, all);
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

}  // namespace himm::testing
