#pragma once

// himm's mutex, its scoped lock and its condition variable, annotated for Clang's
// thread-safety analysis: a member declared HIMM_GUARDED_BY(mu_) can be read or written only
// where the compiler sees mu_ held, and the clang tree builds with -Wthread-safety as an
// error (CMakeLists.txt). Under GCC the annotations are empty and the types are std::mutex,
// std::unique_lock and std::condition_variable with nothing added.
//
//   Mutex mu_;
//   std::deque<Job> jobs_ HIMM_GUARDED_BY(mu_);
//   void Push(Job j) HIMM_EXCLUDES(mu_) { MutexLock lock(mu_); jobs_.push_back(j); }
//   void PopLocked() HIMM_REQUIRES(mu_);
//
// A predicate that reads guarded members names the mutex it needs:
//   cv_.Wait(lock, [&]() HIMM_REQUIRES(mu_) { return !jobs_.empty(); });

#include <chrono>
#include <condition_variable>
#include <mutex>
#include <shared_mutex>

#if defined(__clang__)
#define HIMM_THREAD_ANNOTATION(x) __attribute__((x))
#else
#define HIMM_THREAD_ANNOTATION(x)
#endif

#define HIMM_CAPABILITY(name) HIMM_THREAD_ANNOTATION(capability(name))
#define HIMM_SCOPED_CAPABILITY HIMM_THREAD_ANNOTATION(scoped_lockable)
#define HIMM_GUARDED_BY(mu) HIMM_THREAD_ANNOTATION(guarded_by(mu))
#define HIMM_PT_GUARDED_BY(mu) HIMM_THREAD_ANNOTATION(pt_guarded_by(mu))
#define HIMM_REQUIRES(...) HIMM_THREAD_ANNOTATION(requires_capability(__VA_ARGS__))
#define HIMM_REQUIRES_SHARED(...) HIMM_THREAD_ANNOTATION(requires_shared_capability(__VA_ARGS__))
#define HIMM_EXCLUDES(...) HIMM_THREAD_ANNOTATION(locks_excluded(__VA_ARGS__))
#define HIMM_ACQUIRE(...) HIMM_THREAD_ANNOTATION(acquire_capability(__VA_ARGS__))
#define HIMM_RELEASE(...) HIMM_THREAD_ANNOTATION(release_capability(__VA_ARGS__))
#define HIMM_ACQUIRE_SHARED(...) HIMM_THREAD_ANNOTATION(acquire_shared_capability(__VA_ARGS__))
#define HIMM_RELEASE_SHARED(...) HIMM_THREAD_ANNOTATION(release_shared_capability(__VA_ARGS__))
#define HIMM_RELEASE_GENERIC(...) HIMM_THREAD_ANNOTATION(release_generic_capability(__VA_ARGS__))
#define HIMM_TRY_ACQUIRE(...) HIMM_THREAD_ANNOTATION(try_acquire_capability(__VA_ARGS__))
#define HIMM_NO_THREAD_SAFETY_ANALYSIS HIMM_THREAD_ANNOTATION(no_thread_safety_analysis)

namespace himm {

class HIMM_CAPABILITY("mutex") Mutex {
 public:
  Mutex() = default;
  Mutex(const Mutex&) = delete;
  Mutex& operator=(const Mutex&) = delete;

  void Lock() HIMM_ACQUIRE() { mu_.lock(); }
  void Unlock() HIMM_RELEASE() { mu_.unlock(); }
  bool TryLock() HIMM_TRY_ACQUIRE(true) { return mu_.try_lock(); }

 private:
  friend class MutexLock;
  std::mutex mu_;
};

// Holds a Mutex from construction to destruction; Unlock and Lock let go of it and take it
// again in between (the analysis follows both).
class HIMM_SCOPED_CAPABILITY MutexLock {
 public:
  explicit MutexLock(Mutex& mu) HIMM_ACQUIRE(mu) : lock_(mu.mu_) {}
  ~MutexLock() HIMM_RELEASE() {}
  MutexLock(const MutexLock&) = delete;
  MutexLock& operator=(const MutexLock&) = delete;

  void Unlock() HIMM_RELEASE() { lock_.unlock(); }
  void Lock() HIMM_ACQUIRE() { lock_.lock(); }

 private:
  friend class CondVar;
  std::unique_lock<std::mutex> lock_;
};

// Many readers or one writer.
class HIMM_CAPABILITY("shared mutex") SharedMutex {
 public:
  SharedMutex() = default;
  SharedMutex(const SharedMutex&) = delete;
  SharedMutex& operator=(const SharedMutex&) = delete;

  void Lock() HIMM_ACQUIRE() { mu_.lock(); }
  void Unlock() HIMM_RELEASE() { mu_.unlock(); }
  void LockShared() HIMM_ACQUIRE_SHARED() { mu_.lock_shared(); }
  void UnlockShared() HIMM_RELEASE_SHARED() { mu_.unlock_shared(); }

 private:
  std::shared_mutex mu_;
};

// Holds a SharedMutex exclusively from construction to destruction.
class HIMM_SCOPED_CAPABILITY WriterLock {
 public:
  explicit WriterLock(SharedMutex& mu) HIMM_ACQUIRE(mu) : mu_(mu) { mu_.Lock(); }
  ~WriterLock() HIMM_RELEASE() { mu_.Unlock(); }
  WriterLock(const WriterLock&) = delete;
  WriterLock& operator=(const WriterLock&) = delete;

 private:
  SharedMutex& mu_;
};

// Holds a SharedMutex shared from construction to destruction.
class HIMM_SCOPED_CAPABILITY ReaderLock {
 public:
  explicit ReaderLock(SharedMutex& mu) HIMM_ACQUIRE_SHARED(mu) : mu_(mu) { mu_.LockShared(); }
  ~ReaderLock() HIMM_RELEASE_GENERIC() { mu_.UnlockShared(); }
  ReaderLock(const ReaderLock&) = delete;
  ReaderLock& operator=(const ReaderLock&) = delete;

 private:
  SharedMutex& mu_;
};

// A condition variable waited on under a MutexLock. The waits hold the lock on return, as
// the analysis assumes; a predicate runs with the lock held (annotate it HIMM_REQUIRES).
class CondVar {
 public:
  void NotifyOne() { cv_.notify_one(); }
  void NotifyAll() { cv_.notify_all(); }

  void Wait(MutexLock& lock) { cv_.wait(lock.lock_); }
  template <class Pred>
  void Wait(MutexLock& lock, Pred done) HIMM_NO_THREAD_SAFETY_ANALYSIS {
    cv_.wait(lock.lock_, done);
  }
  // False when `timeout` passed first.
  template <class Rep, class Period>
  bool WaitFor(MutexLock& lock, std::chrono::duration<Rep, Period> timeout) {
    return cv_.wait_for(lock.lock_, timeout) == std::cv_status::no_timeout;
  }
  // What `done` returned last: false when `timeout` passed with it still false.
  template <class Rep, class Period, class Pred>
  bool WaitFor(MutexLock& lock, std::chrono::duration<Rep, Period> timeout,
               Pred done) HIMM_NO_THREAD_SAFETY_ANALYSIS {
    return cv_.wait_for(lock.lock_, timeout, done);
  }
  template <class Clock, class Duration, class Pred>
  bool WaitUntil(MutexLock& lock, std::chrono::time_point<Clock, Duration> deadline,
                 Pred done) HIMM_NO_THREAD_SAFETY_ANALYSIS {
    return cv_.wait_until(lock.lock_, deadline, done);
  }

 private:
  std::condition_variable cv_;
};

}  // namespace himm
