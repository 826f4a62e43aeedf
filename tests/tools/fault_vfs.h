#pragma once

// A SQLite VFS over the platform's default that fails on command, for fault-injection
// tests of the store: writes or fsyncs that fail from the n-th one on, a quota on the total
// size of the files it writes (the disk fills up), a read-only medium. Everything else is
// passed through, so the database stays a real file that a later, fault-free open reads.
// Thread-safe: faults may be armed from any thread while the store works.

#include <atomic>
#include <cstdint>
#include <map>
#include <string>

#include "himm/common/mutex.h"

struct sqlite3_vfs;

namespace himm::testing {

class FaultVfs {
 public:
  // Registers the VFS as `name` (never as the default); one FaultVfs per name at a time.
  explicit FaultVfs(std::string name);
  ~FaultVfs();
  FaultVfs(const FaultVfs&) = delete;
  FaultVfs& operator=(const FaultVfs&) = delete;

  const std::string& name() const { return name_; }

  // From the (n+1)-th write from now on, every write fails with SQLite code `code`
  // (SQLITE_IOERR_WRITE, SQLITE_FULL, SQLITE_READONLY...). n = -1 disarms.
  void FailWritesAfter(int64_t n, int code);
  // From the (n+1)-th sync from now on, every sync fails with SQLITE_IOERR_FSYNC.
  void FailSyncsAfter(int64_t n);
  // The files written through this VFS may hold at most `bytes` in all; a write that would
  // grow them past it fails with SQLITE_FULL, as on a full disk. -1 = no quota.
  void SetQuota(int64_t bytes);
  void ClearFaults();

  int64_t used_bytes() const;
  int64_t failed_writes() const { return failed_writes_; }
  int64_t failed_syncs() const { return failed_syncs_; }

  // For the file methods; not for tests.
  int BeforeWrite(const std::string& path, int64_t offset, int amount);
  int BeforeSync();
  void Resized(const std::string& path, int64_t size);
  void Deleted(const std::string& path);
  sqlite3_vfs* base() const { return base_; }

 private:
  std::string name_;
  sqlite3_vfs* base_;
  sqlite3_vfs* vfs_;
  std::atomic<int64_t> writes_left_{-1};
  std::atomic<int> write_code_{0};
  std::atomic<int64_t> syncs_left_{-1};
  std::atomic<int64_t> failed_writes_{0}, failed_syncs_{0};
  mutable Mutex mu_;
  int64_t quota_ HIMM_GUARDED_BY(mu_) = -1;
  std::map<std::string, int64_t> sizes_ HIMM_GUARDED_BY(mu_);
};

}  // namespace himm::testing
