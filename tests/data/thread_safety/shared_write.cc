// Must not compile under clang -Wthread-safety -Werror: a write under a reader's lock.
#include "himm/common/mutex.h"

class Table {
 public:
  void Set(int v) {
    himm::ReaderLock lock(mu_);
    value_ = v;
  }

 private:
  himm::SharedMutex mu_;
  int value_ HIMM_GUARDED_BY(mu_) = 0;
};

int main() { Table().Set(1); }
