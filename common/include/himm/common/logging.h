#pragma once

// Every himm program logs to stderr, as key=value lines (or JSON objects), so that stdout
// carries only what the program prints, e.g. its --json output.

#include <string>

namespace himm {

// Makes spdlog's default logger, which the libraries log through, write to stderr as
// `program`: format "text" (ts=... level=... key=value ...) or "json", lines at `level`
// ("debug", "info", "warn", ...) and above, flushed from info up.
void LogToStderr(const std::string& program, const std::string& level = "info",
                 const std::string& format = "text");

}  // namespace himm
