#include "himm/common/child_process.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "himm/common/clock.h"

namespace himm {

namespace {
int DecodeWaitStatus(int status) {
  if (WIFEXITED(status)) return WEXITSTATUS(status);
  if (WIFSIGNALED(status)) return 128 + WTERMSIG(status);
  return -1;
}
}  // namespace

std::string ReadTextFile(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

ChildProcess::~ChildProcess() {
  if (pid_ > 0) Stop(SIGKILL);
}

bool ChildProcess::Start(const std::string& program, const std::vector<std::string>& args,
                         const std::string& out_path, const std::string& err_path, bool append) {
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
  pid_ = pid;
  return pid > 0;
}

int ChildProcess::Stop(int sig) {
  if (pid_ <= 0) return -1;
  kill(pid_, sig);
  return Wait();
}

int ChildProcess::Wait() {
  if (pid_ <= 0) return -1;
  int status = 0;
  waitpid(pid_, &status, 0);
  pid_ = -1;
  return DecodeWaitStatus(status);
}

std::optional<int> ChildProcess::WaitFor(int64_t timeout_ms) {
  if (pid_ <= 0) return -1;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  for (;;) {
    int status = 0;
    if (waitpid(pid_, &status, WNOHANG) == pid_) {
      pid_ = -1;
      return DecodeWaitStatus(status);
    }
    if (std::chrono::steady_clock::now() >= deadline) return std::nullopt;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
}

std::string TailLines(const std::string& text, size_t lines) {
  // A last line without its newline counts as a line too.
  size_t at = text.size();
  if (at > 0 && text.back() == '\n') --at;
  for (size_t n = 0; n < lines; ++n) {
    if (at == 0) return text;
    at = text.rfind('\n', at - 1);
    if (at == std::string::npos) return text;
  }
  return text.substr(at + 1);
}

ProcessResult Run(const std::string& program, const std::vector<std::string>& args,
                  int64_t timeout_ms) {
  const std::string base =
      (std::filesystem::temp_directory_path() / RandomId("himm-proc-")).string();
  ChildProcess child;
  ProcessResult r;
  if (!child.Start(program, args, base + ".out", base + ".err")) return r;
  std::optional<int> code = timeout_ms > 0 ? child.WaitFor(timeout_ms) : child.Wait();
  if (!code) child.Stop(SIGKILL);
  r.exit_code = code.value_or(-1);
  r.out = ReadTextFile(base + ".out");
  r.err = ReadTextFile(base + ".err");
  if (!code) {
    r.err += "\n" + program + " was still running after " + std::to_string(timeout_ms) +
             " ms and was killed\n";
  }
  std::filesystem::remove(base + ".out");
  std::filesystem::remove(base + ".err");
  return r;
}

std::pair<std::string, std::vector<std::string>> Wrapped(const std::vector<std::string>& wrapper,
                                                         const std::string& program,
                                                         std::vector<std::string> args) {
  if (wrapper.empty()) return {program, std::move(args)};
  std::vector<std::string> all(wrapper.begin() + 1, wrapper.end());
  all.push_back(program);
  all.insert(all.end(), args.begin(), args.end());
  return {wrapper.front(), std::move(all)};
}

std::string SelfPath(const std::string& fallback) {
  char buf[4096];
  const ssize_t n = ::readlink("/proc/self/exe", buf, sizeof buf - 1);
  return n > 0 ? std::string(buf, static_cast<size_t>(n)) : fallback;
}

}  // namespace himm
