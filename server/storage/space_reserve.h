#pragma once

// A file of reserved disk space (`<db>.reserve`) that the store gives up when the disk is
// full, so that deleting episodes, the way to win space back, still has room to write its
// transaction. Written through the same SQLite VFS as the database, so that a test's
// faulty VFS sees it like any other file. Thread-safe.

#include <cstdint>
#include <string>

#include "himm/common/mutex.h"

namespace himm::server {

class SpaceReserve {
 public:
  // `bytes` 0 makes a reserve that holds nothing; `vfs` empty is SQLite's default.
  SpaceReserve(std::string path, uint64_t bytes, std::string vfs);

  // Writes the reserve file if it is not held. Returns whether it is held afterwards; a
  // full disk leaves it released (and no partial file behind).
  bool Take();
  // Deletes the reserve file. Returns true when there was one to give up.
  bool Release();
  bool held() const;
  uint64_t bytes() const { return bytes_; }

 private:
  const std::string path_;
  const uint64_t bytes_;
  const std::string vfs_;
  mutable Mutex mu_;
  bool held_ HIMM_GUARDED_BY(mu_) = false;
};

}  // namespace himm::server
