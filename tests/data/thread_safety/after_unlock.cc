// Must not compile under clang -Wthread-safety -Werror: a write after the lock let go.
#include "himm/common/mutex.h"

class Counter {
 public:
  void Add() {
    himm::MutexLock lock(mu_);
    lock.Unlock();
    ++n_;
  }

 private:
  himm::Mutex mu_;
  int n_ HIMM_GUARDED_BY(mu_) = 0;
};

int main() { Counter().Add(); }
