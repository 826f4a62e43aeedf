// Compiles under clang -Wthread-safety -Werror: every guarded access holds its lock.
#include "himm/common/mutex.h"

namespace {

class Counter {
 public:
  void Add() {
    himm::MutexLock lock(mu_);
    ++n_;
    AddLocked();
  }
  int WaitPositive() {
    himm::MutexLock lock(mu_);
    cv_.Wait(lock, [&]() HIMM_REQUIRES(mu_) { return n_ > 0; });
    return n_;
  }
  int Relock() {
    himm::MutexLock lock(mu_);
    lock.Unlock();
    lock.Lock();
    return n_;
  }
  int Shared() {
    himm::ReaderLock lock(shared_mu_);
    return table_;
  }

 private:
  void AddLocked() HIMM_REQUIRES(mu_) { ++n_; }
  himm::Mutex mu_;
  himm::CondVar cv_;
  int n_ HIMM_GUARDED_BY(mu_) = 0;
  himm::SharedMutex shared_mu_;
  int table_ HIMM_GUARDED_BY(shared_mu_) = 0;
};

}  // namespace

int main() {
  Counter c;
  c.Add();
  return c.WaitPositive() + c.Relock() + c.Shared() > 0 ? 0 : 1;
}
