#pragma once

#include <chrono>
#include <cstddef>
#include <deque>
#include <functional>
#include <thread>
#include <vector>

#include "himm/common/mutex.h"
#include "himm/common/service_types.h"

namespace himm::server {

// A fixed set of threads running jobs from one bounded queue. TrySubmit refuses work when
// the queue is full, so an overloaded server answers "busy" instead of growing without
// bound. Thread-safe.
class WorkerPool {
 public:
  WorkerPool(size_t threads, size_t capacity);
  ~WorkerPool();  // Drains.

  // Queues `job`; false when the queue is full or the pool is draining.
  bool TrySubmit(std::function<void()> job);
  // Stops accepting jobs, runs the queued ones for up to `timeout`, drops those still not
  // started then (their clients time out and retry), and joins the threads. Returns how many
  // were dropped. Idempotent.
  size_t Drain(std::chrono::milliseconds timeout = std::chrono::hours(24));

  size_t depth() const;
  size_t capacity() const { return capacity_; }

 private:
  void Run();

  const size_t capacity_;
  mutable Mutex mu_;
  CondVar cv_;
  CondVar idle_cv_;
  std::deque<std::function<void()>> jobs_ HIMM_GUARDED_BY(mu_);
  bool draining_ HIMM_GUARDED_BY(mu_) = false;
  std::vector<std::thread> threads_;
};

// The pool as the "requests" queue that ServerStatus and /diagnostics report: the DDS
// edge's requests waiting for a worker.
ServerInfo::Queue RequestQueue(const WorkerPool& pool);

}  // namespace himm::server
