#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>

namespace himm::ctl {

// A progress bar on stderr: redrawn in place on a terminal, a line per 10% otherwise (so
// logs of non-interactive runs stay readable). Not thread-safe.
class Progress {
 public:
  Progress(std::string label, size_t total);
  void Update(size_t done);
  // For work whose size is known only once it starts.
  void SetTotal(size_t total) { total_ = total; }
  // Draws the final state and ends the line.
  void Finish();

 private:
  void Draw(size_t done);

  std::string label_;
  size_t total_;
  bool tty_;
  int64_t start_ns_;
  int last_decile_ = -1;
  int64_t last_draw_ns_ = 0;
  size_t done_ = 0;
  std::optional<size_t> first_done_;  // what the first Update reported
};

}  // namespace himm::ctl
