#include "fault_vfs.h"

#include <sqlite3.h>

#include <cstring>
#include <memory>

namespace himm::testing {
namespace {

// A file opened through the fault VFS: our methods in front, the real file right behind.
struct FaultFile {
  sqlite3_file base;
  FaultVfs* owner;
  std::string* path;
  sqlite3_file* real() { return reinterpret_cast<sqlite3_file*>(this + 1); }
};

FaultFile* Of(sqlite3_file* f) { return reinterpret_cast<FaultFile*>(f); }
FaultVfs* Owner(sqlite3_vfs* v) { return static_cast<FaultVfs*>(v->pAppData); }

int Close(sqlite3_file* f) {
  FaultFile* ff = Of(f);
  const int rc = ff->real()->pMethods->xClose(ff->real());
  delete ff->path;
  return rc;
}
int Read(sqlite3_file* f, void* buf, int n, sqlite3_int64 off) {
  return Of(f)->real()->pMethods->xRead(Of(f)->real(), buf, n, off);
}
int Write(sqlite3_file* f, const void* buf, int n, sqlite3_int64 off) {
  FaultFile* ff = Of(f);
  if (const int rc = ff->owner->BeforeWrite(*ff->path, off, n); rc != SQLITE_OK) return rc;
  return ff->real()->pMethods->xWrite(ff->real(), buf, n, off);
}
int Truncate(sqlite3_file* f, sqlite3_int64 size) {
  FaultFile* ff = Of(f);
  const int rc = ff->real()->pMethods->xTruncate(ff->real(), size);
  if (rc == SQLITE_OK) ff->owner->Resized(*ff->path, size);
  return rc;
}
int Sync(sqlite3_file* f, int flags) {
  FaultFile* ff = Of(f);
  if (const int rc = ff->owner->BeforeSync(); rc != SQLITE_OK) return rc;
  return ff->real()->pMethods->xSync(ff->real(), flags);
}
int FileSize(sqlite3_file* f, sqlite3_int64* size) {
  return Of(f)->real()->pMethods->xFileSize(Of(f)->real(), size);
}
int Lock(sqlite3_file* f, int l) { return Of(f)->real()->pMethods->xLock(Of(f)->real(), l); }
int Unlock(sqlite3_file* f, int l) { return Of(f)->real()->pMethods->xUnlock(Of(f)->real(), l); }
int CheckLock(sqlite3_file* f, int* out) {
  return Of(f)->real()->pMethods->xCheckReservedLock(Of(f)->real(), out);
}
int FileControl(sqlite3_file* f, int op, void* arg) {
  return Of(f)->real()->pMethods->xFileControl(Of(f)->real(), op, arg);
}
int SectorSize(sqlite3_file* f) { return Of(f)->real()->pMethods->xSectorSize(Of(f)->real()); }
int DeviceCharacteristics(sqlite3_file* f) {
  return Of(f)->real()->pMethods->xDeviceCharacteristics(Of(f)->real());
}
int ShmMap(sqlite3_file* f, int region, int size, int extend, void volatile** out) {
  return Of(f)->real()->pMethods->xShmMap(Of(f)->real(), region, size, extend, out);
}
int ShmLock(sqlite3_file* f, int offset, int n, int flags) {
  return Of(f)->real()->pMethods->xShmLock(Of(f)->real(), offset, n, flags);
}
void ShmBarrier(sqlite3_file* f) { Of(f)->real()->pMethods->xShmBarrier(Of(f)->real()); }
int ShmUnmap(sqlite3_file* f, int del) {
  return Of(f)->real()->pMethods->xShmUnmap(Of(f)->real(), del);
}

const sqlite3_io_methods kMethods = {2,
                                     Close,
                                     Read,
                                     Write,
                                     Truncate,
                                     Sync,
                                     FileSize,
                                     Lock,
                                     Unlock,
                                     CheckLock,
                                     FileControl,
                                     SectorSize,
                                     DeviceCharacteristics,
                                     ShmMap,
                                     ShmLock,
                                     ShmBarrier,
                                     ShmUnmap,
                                     nullptr,
                                     nullptr};

int Open(sqlite3_vfs* v, const char* name, sqlite3_file* f, int flags, int* out_flags) {
  FaultVfs* owner = Owner(v);
  auto* ff = Of(f);
  ff->base.pMethods = nullptr;
  sqlite3_vfs* base = owner->base();
  const int rc = base->xOpen(base, name, ff->real(), flags, out_flags);
  if (rc != SQLITE_OK) return rc;
  ff->owner = owner;
  ff->path = new std::string(name != nullptr ? name : "");
  sqlite3_int64 size = 0;
  if (ff->real()->pMethods->xFileSize(ff->real(), &size) == SQLITE_OK) {
    owner->Resized(*ff->path, size);
  }
  ff->base.pMethods = &kMethods;
  return SQLITE_OK;
}
int Delete(sqlite3_vfs* v, const char* name, int sync) {
  const int rc = Owner(v)->base()->xDelete(Owner(v)->base(), name, sync);
  if (rc == SQLITE_OK) Owner(v)->Deleted(name);
  return rc;
}
int Access(sqlite3_vfs* v, const char* name, int flags, int* out) {
  return Owner(v)->base()->xAccess(Owner(v)->base(), name, flags, out);
}
int FullPathname(sqlite3_vfs* v, const char* name, int n, char* out) {
  return Owner(v)->base()->xFullPathname(Owner(v)->base(), name, n, out);
}
void* DlOpen(sqlite3_vfs* v, const char* name) {
  return Owner(v)->base()->xDlOpen(Owner(v)->base(), name);
}
void DlError(sqlite3_vfs* v, int n, char* out) {
  Owner(v)->base()->xDlError(Owner(v)->base(), n, out);
}
void (*DlSym(sqlite3_vfs* v, void* h, const char* sym))(void) {
  return Owner(v)->base()->xDlSym(Owner(v)->base(), h, sym);
}
void DlClose(sqlite3_vfs* v, void* h) { Owner(v)->base()->xDlClose(Owner(v)->base(), h); }
int Randomness(sqlite3_vfs* v, int n, char* out) {
  return Owner(v)->base()->xRandomness(Owner(v)->base(), n, out);
}
int Sleep(sqlite3_vfs* v, int us) { return Owner(v)->base()->xSleep(Owner(v)->base(), us); }
int CurrentTime(sqlite3_vfs* v, double* out) {
  return Owner(v)->base()->xCurrentTime(Owner(v)->base(), out);
}
int GetLastError(sqlite3_vfs* v, int n, char* out) {
  return Owner(v)->base()->xGetLastError(Owner(v)->base(), n, out);
}
int CurrentTimeInt64(sqlite3_vfs* v, sqlite3_int64* out) {
  return Owner(v)->base()->xCurrentTimeInt64(Owner(v)->base(), out);
}

}  // namespace

FaultVfs::FaultVfs(std::string name) : name_(std::move(name)), base_(sqlite3_vfs_find(nullptr)) {
  vfs_ = new sqlite3_vfs{};
  vfs_->iVersion = 2;
  vfs_->szOsFile = static_cast<int>(sizeof(FaultFile)) + base_->szOsFile;
  vfs_->mxPathname = base_->mxPathname;
  vfs_->zName = name_.c_str();
  vfs_->pAppData = this;
  vfs_->xOpen = Open;
  vfs_->xDelete = Delete;
  vfs_->xAccess = Access;
  vfs_->xFullPathname = FullPathname;
  vfs_->xDlOpen = DlOpen;
  vfs_->xDlError = DlError;
  vfs_->xDlSym = DlSym;
  vfs_->xDlClose = DlClose;
  vfs_->xRandomness = Randomness;
  vfs_->xSleep = Sleep;
  vfs_->xCurrentTime = CurrentTime;
  vfs_->xGetLastError = GetLastError;
  vfs_->xCurrentTimeInt64 = CurrentTimeInt64;
  sqlite3_vfs_register(vfs_, 0);
}

FaultVfs::~FaultVfs() {
  sqlite3_vfs_unregister(vfs_);
  delete vfs_;
}

void FaultVfs::FailWritesAfter(int64_t n, int code) {
  write_code_ = code;
  writes_left_ = n;
}
void FaultVfs::FailSyncsAfter(int64_t n) { syncs_left_ = n; }
void FaultVfs::SetQuota(int64_t bytes) {
  MutexLock lock(mu_);
  quota_ = bytes;
}
void FaultVfs::ClearFaults() {
  writes_left_ = -1;
  syncs_left_ = -1;
  SetQuota(-1);
}

int64_t FaultVfs::used_bytes() const {
  MutexLock lock(mu_);
  int64_t used = 0;
  for (const auto& [path, size] : sizes_) used += size;
  return used;
}

int FaultVfs::BeforeWrite(const std::string& path, int64_t offset, int amount) {
  // Counts down to 0, then stays at 0: every later write fails.
  int64_t left = writes_left_.load();
  while (left > 0 && !writes_left_.compare_exchange_weak(left, left - 1)) {
  }
  if (left == 0) {
    ++failed_writes_;
    return write_code_;
  }
  MutexLock lock(mu_);
  int64_t& size = sizes_[path];
  const int64_t end = offset + amount;
  if (end > size) {
    if (quota_ >= 0) {
      int64_t used = 0;
      for (const auto& [p, s] : sizes_) used += s;
      if (used + (end - size) > quota_) {
        ++failed_writes_;
        return SQLITE_FULL;
      }
    }
    size = end;
  }
  return SQLITE_OK;
}

int FaultVfs::BeforeSync() {
  int64_t left = syncs_left_.load();
  while (left > 0 && !syncs_left_.compare_exchange_weak(left, left - 1)) {
  }
  if (left == 0) {
    ++failed_syncs_;
    return SQLITE_IOERR_FSYNC;
  }
  return SQLITE_OK;
}

void FaultVfs::Resized(const std::string& path, int64_t size) {
  MutexLock lock(mu_);
  sizes_[path] = size;
}

void FaultVfs::Deleted(const std::string& path) {
  MutexLock lock(mu_);
  sizes_.erase(path);
}

}  // namespace himm::testing
