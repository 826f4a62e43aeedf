#include "himm/common/logging.h"

#include <google/protobuf/stubs/logging.h>
#include <spdlog/sinks/stdout_sinks.h>
#include <spdlog/spdlog.h>

#include "himm/common/text.h"

namespace himm {
namespace {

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

}  // namespace

void LogToStderr(const std::string& program, const std::string& level, const std::string& format) {
  auto logger = spdlog::get(program);
  if (logger == nullptr) logger = spdlog::stderr_logger_mt(program);
  if (format == "json") {
    logger->set_pattern(R"({"ts":"%Y-%m-%dT%H:%M:%S.%fZ","level":"%l","msg":"%v"})",
                        spdlog::pattern_time_type::utc);
  } else {
    logger->set_pattern("ts=%Y-%m-%dT%H:%M:%S.%fZ level=%l %v", spdlog::pattern_time_type::utc);
  }
  spdlog::set_default_logger(logger);
  spdlog::set_level(spdlog::level::from_str(level));
  spdlog::flush_on(spdlog::level::info);
  google::protobuf::SetLogHandler(ProtobufLog);
}

}  // namespace himm
