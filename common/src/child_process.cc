#include "himm/common/child_process.h"

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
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
// What a process that does not end is doing, from /proc: its program (a child that never
// reached exec is still the parent's) and where each of its threads waits in the kernel.
std::string DescribeProcess(pid_t pid) {
  namespace fs = std::filesystem;
  const fs::path proc = "/proc/" + std::to_string(pid);
  std::error_code ec;
  std::string out = fs::read_symlink(proc / "exe", ec).string();
  if (ec) return "gone from /proc";
  out += " (pid " + std::to_string(pid) + ");";
  int shown = 0;
  for (const auto& task : fs::directory_iterator(proc / "task", ec)) {
    if (++shown > 16) {
      out += " ...";
      break;
    }
    std::string comm = ReadTextFile((task.path() / "comm").string());
    while (!comm.empty() && comm.back() == '\n') comm.pop_back();
    const std::string wchan = ReadTextFile((task.path() / "wchan").string());
    out += " " + comm + " in " + (wchan.empty() || wchan == "0" ? "user space" : wchan) + ",";
  }
  if (out.back() == ',') out.pop_back();
  return out;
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
  // posix_spawn, not fork: callers have threads (a test's concurrent sessions, DDS), and a
  // forked child that allocates before exec can deadlock on an allocator lock another thread
  // held at the fork (sanitizer allocators install no fork handlers).
  std::vector<char*> argv;
  argv.push_back(const_cast<char*>(program.c_str()));
  for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  int rc = posix_spawn_file_actions_init(&actions);
  if (rc != 0) {
    errno = rc;
    return false;
  }
  const int mode = O_WRONLY | O_CREAT | (append ? O_APPEND : O_TRUNC);
  rc = posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, out_path.c_str(), mode, 0644);
  if (rc == 0) {
    rc = out_path == err_path
             ? posix_spawn_file_actions_adddup2(&actions, STDOUT_FILENO, STDERR_FILENO)
             : posix_spawn_file_actions_addopen(&actions, STDERR_FILENO, err_path.c_str(), mode,
                                                0644);
  }
  pid_t pid = -1;
  if (rc == 0) rc = posix_spawn(&pid, program.c_str(), &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0) {
    errno = rc;  // what went wrong, for the caller's message
    return false;
  }
  pid_ = pid;
  return true;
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
  if (!child.Start(program, args, base + ".out", base + ".err")) {
    r.err = program + " could not be started: " + std::strerror(errno) + "\n";
    return r;
  }
  std::optional<int> code = timeout_ms > 0 ? child.WaitFor(timeout_ms) : child.Wait();
  const std::string hung = code ? std::string() : DescribeProcess(child.pid());
  if (!code) child.Stop(SIGKILL);
  r.exit_code = code.value_or(-1);
  r.out = ReadTextFile(base + ".out");
  r.err = ReadTextFile(base + ".err");
  if (!code) {
    r.err += "\n" + program + " was still running after " + std::to_string(timeout_ms) +
             " ms and was killed; it was " + hung + "\n";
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
