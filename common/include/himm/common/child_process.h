#pragma once

// Child processes for tests, benchmarks and the simulated fleet: start a program with its output
// captured in files, signal it, wait for it.

#include <sys/types.h>

#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace himm {

class ChildProcess {
 public:
  ChildProcess() = default;
  ~ChildProcess();  // SIGKILL if still running
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;

  // Starts `program` with `args`; stdout and stderr go to `out_path` and `err_path` (the
  // same file is fine), appended to when `append`. Returns false when it cannot be started
  // (no such program, an output file that cannot be opened).
  bool Start(const std::string& program, const std::vector<std::string>& args,
             const std::string& out_path, const std::string& err_path, bool append = false);
  // Sends `sig` and waits; returns the exit code, or 128 + signal when killed.
  int Stop(int sig);
  // Waits for the process to exit by itself; returns as Stop does.
  int Wait();
  // Waits at most `timeout_ms`: the exit code as Wait returns it, or nullopt while running.
  std::optional<int> WaitFor(int64_t timeout_ms);
  bool running() const { return pid_ > 0; }
  pid_t pid() const { return pid_; }

 private:
  pid_t pid_ = -1;
};

struct ProcessResult {
  int exit_code = -1;
  std::string out;
  std::string err;
};

// Runs a program to completion, capturing stdout and stderr. With `timeout_ms` > 0, a program
// still running then is killed (SIGKILL): exit code -1, and stderr says so after what it wrote.
ProcessResult Run(const std::string& program, const std::vector<std::string>& args,
                  int64_t timeout_ms = 0);

// `program args` run under `wrapper` (e.g. {"/usr/sbin/ip", "netns", "exec", "NS"}; {} =
// directly): the program to start and its arguments.
std::pair<std::string, std::vector<std::string>> Wrapped(const std::vector<std::string>& wrapper,
                                                         const std::string& program,
                                                         std::vector<std::string> args);

std::string ReadTextFile(const std::string& path);
// The last `lines` lines of `text` (all of it when it has fewer), for quoting a log.
std::string TailLines(const std::string& text, size_t lines);

// This program's own executable (from /proc/self/exe), for starting itself as a child;
// `fallback` when that cannot be read.
std::string SelfPath(const std::string& fallback);

}  // namespace himm
