#pragma once

// Every himm program logs to stderr, as key=value lines (or JSON objects), so that stdout
// carries only what the program prints, e.g. its --json output.

#include <string>

namespace himm {

// Makes spdlog's default logger, which the libraries log through, write to `fd` (stderr) as
// `program`: format "text" (ts=... level=... key=value ...) or "json" (one object a line, the
// message escaped), lines at `level` ("debug", "info", "warn", ...) and above, flushed from
// info up. protobuf's messages come through it too.
void LogToStderr(const std::string& program, const std::string& level = "info",
                 const std::string& format = "text", int fd = 2);

// For a long-running program: what libraries write to stderr themselves (libpng's and
// libjpeg's warnings, OpenCV's, an abort message, a sanitizer's report) reaches the log as
// its own lines, `event=library_log source=stderr msg='...'` at level warning, instead of
// unstructured text among them. fd 2 becomes a pipe to a relay process forked here, which
// outlives a crash of the program and passes on all it read before it exits; the log itself
// writes to the real stderr. Sets up the log as LogToStderr does (and logs why when the relay
// cannot start); ignores SIGPIPE. Call it from main before any thread starts (it forks).
void RelayLibraryOutput(const std::string& program, const std::string& level,
                        const std::string& format);

}  // namespace himm
