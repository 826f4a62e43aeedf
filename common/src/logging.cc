#include "himm/common/logging.h"

#include <fcntl.h>
#include <google/protobuf/stubs/logging.h>
#include <spdlog/pattern_formatter.h>
#include <spdlog/sinks/base_sink.h>
#include <spdlog/spdlog.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <mutex>

#include "himm/common/text.h"

namespace himm {
namespace {

// Writes all of `n` bytes to `fd`, retrying short writes; gives up quietly on an error (a log
// has nowhere to report its own failure).
void WriteAll(int fd, const char* data, size_t n) {
  while (n > 0) {
    const ssize_t w = ::write(fd, data, n);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) return;
    data += w;
    n -= static_cast<size_t>(w);
  }
}

// The log's lines go to one file descriptor: stderr, or the real stderr once fd 2 is the
// pipe to the relay.
class FdSink final : public spdlog::sinks::base_sink<std::mutex> {
 public:
  explicit FdSink(int fd) : fd_(fd) {}

 protected:
  void sink_it_(const spdlog::details::log_msg& msg) override {
    spdlog::memory_buf_t line;
    formatter_->format(msg, line);
    WriteAll(fd_, line.data(), line.size());
  }
  void flush_() override {}

 private:
  const int fd_;
};

// `text` as the inside of a JSON string.
std::string JsonEscaped(std::string_view text) {
  std::string out;
  for (char c : RepairUtf8(text, true)) {
    const auto b = static_cast<unsigned char>(c);
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (b < 0x20) {
      char hex[8];
      std::snprintf(hex, sizeof hex, "\\u%04x", b);
      out += hex;
    } else {
      out += c;
    }
  }
  return out;
}

// %* in a pattern: the message escaped for a JSON string (quotes in reason="..." would end
// it otherwise).
class JsonMessage final : public spdlog::custom_flag_formatter {
 public:
  void format(const spdlog::details::log_msg& msg, const std::tm&,
              spdlog::memory_buf_t& dest) override {
    const std::string escaped =
        JsonEscaped(std::string_view(msg.payload.data(), msg.payload.size()));
    dest.append(escaped.data(), escaped.data() + escaped.size());
  }
  std::unique_ptr<custom_flag_formatter> clone() const override {
    return std::make_unique<JsonMessage>();
  }
};

// protobuf's messages as himm's log lines, instead of its own "[libprotobuf ERROR ...]".
void ProtobufLog(google::protobuf::LogLevel level, const char* file, int line,
                 const std::string& message) {
  const auto spd = level == google::protobuf::LOGLEVEL_INFO      ? spdlog::level::debug
                   : level == google::protobuf::LOGLEVEL_WARNING ? spdlog::level::warn
                   : level == google::protobuf::LOGLEVEL_ERROR   ? spdlog::level::err
                                                                 : spdlog::level::critical;
  spdlog::log(spd, "event=library_log library=protobuf source={}:{} msg={}", file, line,
              Printable(message, 512));
}

// One line a library wrote to stderr, as a log line of `format` at level warn.
std::string RelayedLine(std::string_view line, const std::string& format) {
  timespec now{};
  clock_gettime(CLOCK_REALTIME, &now);
  std::tm tm{};
  gmtime_r(&now.tv_sec, &tm);
  char ts[40];
  const size_t n = std::strftime(ts, sizeof ts, "%Y-%m-%dT%H:%M:%S", &tm);
  std::snprintf(ts + n, sizeof ts - n, ".%06ldZ", now.tv_nsec / 1000);
  const std::string msg = "event=library_log source=stderr msg=" + Printable(line, 2048);
  if (format == "json") {
    return std::string("{\"ts\":\"") + ts + "\",\"level\":\"warning\",\"msg\":\"" +
           JsonEscaped(msg) + "\"}\n";
  }
  return std::string("ts=") + ts + " level=warning " + msg + "\n";
}

// The relay: reads what arrives on `in` and writes it to `out` line by line, until every
// writer has closed the pipe.
[[noreturn]] void RunRelay(int in, int out, const std::string& format) {
  std::string pending;
  char buf[4096];
  while (true) {
    const ssize_t n = ::read(in, buf, sizeof buf);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    pending.append(buf, static_cast<size_t>(n));
    size_t start = 0;
    for (size_t nl; (nl = pending.find('\n', start)) != std::string::npos; start = nl + 1) {
      if (nl > start) {
        const std::string line =
            RelayedLine(std::string_view(pending).substr(start, nl - start), format);
        WriteAll(out, line.data(), line.size());
      }
    }
    pending.erase(0, start);
    if (pending.size() > 8192) {  // a very long line without an end: pass it on in parts
      const std::string line = RelayedLine(pending, format);
      WriteAll(out, line.data(), line.size());
      pending.clear();
    }
  }
  if (!pending.empty()) {
    const std::string line = RelayedLine(pending, format);
    WriteAll(out, line.data(), line.size());
  }
  _exit(0);
}

}  // namespace

void LogToStderr(const std::string& program, const std::string& level, const std::string& format,
                 int fd) {
  spdlog::drop(program);
  auto logger = std::make_shared<spdlog::logger>(program, std::make_shared<FdSink>(fd));
  auto formatter = std::make_unique<spdlog::pattern_formatter>(spdlog::pattern_time_type::utc);
  if (format == "json") {
    formatter->add_flag<JsonMessage>('*').set_pattern(
        R"({"ts":"%Y-%m-%dT%H:%M:%S.%fZ","level":"%l","msg":"%*"})");
  } else {
    formatter->set_pattern("ts=%Y-%m-%dT%H:%M:%S.%fZ level=%l %v");
  }
  logger->set_formatter(std::move(formatter));
  spdlog::register_logger(logger);
  spdlog::set_default_logger(logger);
  spdlog::set_level(spdlog::level::from_str(level));
  spdlog::flush_on(spdlog::level::info);
  google::protobuf::SetLogHandler(ProtobufLog);
}

void RelayLibraryOutput(const std::string& program, const std::string& level,
                        const std::string& format) {
  LogToStderr(program, level, format);
  // A relay gone (killed on its own) must not take the program with it at its next write.
  std::signal(SIGPIPE, SIG_IGN);
  const int real = ::fcntl(2, F_DUPFD_CLOEXEC, 3);
  int pipe_fds[2];
  if (real < 0 || ::pipe2(pipe_fds, O_CLOEXEC) != 0) {
    if (real >= 0) ::close(real);
    spdlog::warn("event=stderr_relay_off reason=\"{}\"", std::strerror(errno));
    return;
  }
  const pid_t relay = ::fork();
  if (relay < 0) {
    spdlog::warn("event=stderr_relay_off reason=\"{}\"", std::strerror(errno));
    ::close(real);
    ::close(pipe_fds[0]);
    ::close(pipe_fds[1]);
    return;
  }
  if (relay == 0) {
    ::close(pipe_fds[1]);
    ::close(2);  // the relay holds no write end of its own pipe: it ends when the program does
    RunRelay(pipe_fds[0], real, format);
  }
  ::close(pipe_fds[0]);
  ::dup2(pipe_fds[1], 2);  // without O_CLOEXEC: children the program starts write there too
  ::close(pipe_fds[1]);
  LogToStderr(program, level, format, real);
}

}  // namespace himm
