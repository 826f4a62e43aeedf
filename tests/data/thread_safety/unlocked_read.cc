// Must not compile under clang -Wthread-safety -Werror: a guarded member read without its lock.
#include "himm/common/mutex.h"

class Counter {
 public:
  int Read() { return n_; }

 private:
  himm::Mutex mu_;
  int n_ HIMM_GUARDED_BY(mu_) = 0;
};

int main() { return Counter().Read(); }
