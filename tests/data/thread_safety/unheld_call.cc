// Must not compile under clang -Wthread-safety -Werror: a function that requires the lock,
// called without it.
#include "himm/common/mutex.h"

class Counter {
 public:
  void Add() { AddLocked(); }

 private:
  void AddLocked() HIMM_REQUIRES(mu_) { ++n_; }
  himm::Mutex mu_;
  int n_ HIMM_GUARDED_BY(mu_) = 0;
};

int main() { Counter().Add(); }
