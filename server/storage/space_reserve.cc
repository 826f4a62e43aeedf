#include "space_reserve.h"

#include <sqlite3.h>

#include <algorithm>
#include <memory>
#include <vector>

namespace himm::server {
namespace {

constexpr int kFlags = SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_MAIN_JOURNAL;

sqlite3_vfs* Find(const std::string& name) {
  return sqlite3_vfs_find(name.empty() ? nullptr : name.c_str());
}

}  // namespace

SpaceReserve::SpaceReserve(std::string path, uint64_t bytes, std::string vfs)
    : path_(std::move(path)), bytes_(bytes), vfs_(std::move(vfs)) {}

bool SpaceReserve::Take() {
  MutexLock lock(mu_);
  if (held_ || bytes_ == 0) return held_;
  sqlite3_vfs* vfs = Find(vfs_);
  if (vfs == nullptr) return false;
  auto file_mem = std::make_unique<uint8_t[]>(static_cast<size_t>(vfs->szOsFile));
  auto* file = reinterpret_cast<sqlite3_file*>(file_mem.get());
  int out_flags = 0;
  if (vfs->xOpen(vfs, path_.c_str(), file, kFlags, &out_flags) != SQLITE_OK) {
    if (file->pMethods != nullptr) file->pMethods->xClose(file);
    return false;
  }
  // In page-sized pieces: the unix VFS refuses single writes of a megabyte as SQLITE_FULL.
  const std::vector<uint8_t> zeros(64u << 10, 0);
  bool ok = true;
  for (uint64_t at = 0; ok && at < bytes_; at += zeros.size()) {
    const auto n = static_cast<int>(std::min<uint64_t>(zeros.size(), bytes_ - at));
    ok = file->pMethods->xWrite(file, zeros.data(), n, static_cast<sqlite3_int64>(at)) == SQLITE_OK;
  }
  ok = ok && file->pMethods->xSync(file, SQLITE_SYNC_NORMAL) == SQLITE_OK;
  file->pMethods->xClose(file);
  if (!ok) {
    vfs->xDelete(vfs, path_.c_str(), 0);
    return false;
  }
  held_ = true;
  return true;
}

bool SpaceReserve::Release() {
  MutexLock lock(mu_);
  if (!held_) return false;
  sqlite3_vfs* vfs = Find(vfs_);
  held_ = false;
  return vfs != nullptr && vfs->xDelete(vfs, path_.c_str(), 1) == SQLITE_OK;
}

bool SpaceReserve::held() const {
  MutexLock lock(mu_);
  return held_;
}

}  // namespace himm::server
