#include "himm/server/worker_pool.h"

namespace himm::server {

WorkerPool::WorkerPool(size_t threads, size_t capacity) : capacity_(capacity) {
  threads_.reserve(threads);
  for (size_t i = 0; i < threads; ++i) threads_.emplace_back([this] { Run(); });
}

WorkerPool::~WorkerPool() { Drain(); }

bool WorkerPool::TrySubmit(std::function<void()> job) {
  {
    std::lock_guard lock(mu_);
    if (draining_ || jobs_.size() >= capacity_) return false;
    jobs_.push_back(std::move(job));
  }
  cv_.notify_one();
  return true;
}

size_t WorkerPool::Drain(std::chrono::milliseconds timeout) {
  size_t dropped = 0;
  {
    std::unique_lock lock(mu_);
    draining_ = true;
    cv_.notify_all();
    if (!idle_cv_.wait_for(lock, timeout, [&] { return jobs_.empty(); })) {
      dropped = jobs_.size();
      jobs_.clear();
    }
  }
  for (auto& t : threads_) {
    if (t.joinable()) t.join();
  }
  return dropped;
}

size_t WorkerPool::depth() const {
  std::lock_guard lock(mu_);
  return jobs_.size();
}

void WorkerPool::Run() {
  while (true) {
    std::function<void()> job;
    {
      std::unique_lock lock(mu_);
      cv_.wait(lock, [&] { return draining_ || !jobs_.empty(); });
      if (jobs_.empty()) return;  // draining and nothing left
      job = std::move(jobs_.front());
      jobs_.pop_front();
      if (jobs_.empty()) idle_cv_.notify_all();
    }
    job();
  }
}

}  // namespace himm::server
