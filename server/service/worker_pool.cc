#include "himm/server/worker_pool.h"

namespace himm::server {

WorkerPool::WorkerPool(size_t threads, size_t capacity) : capacity_(capacity) {
  threads_.reserve(threads);
  for (size_t i = 0; i < threads; ++i) threads_.emplace_back([this] { Run(); });
}

WorkerPool::~WorkerPool() { Drain(); }

bool WorkerPool::TrySubmit(std::function<void()> job) {
  {
    MutexLock lock(mu_);
    if (draining_ || jobs_.size() >= capacity_) return false;
    jobs_.push_back(std::move(job));
  }
  cv_.NotifyOne();
  return true;
}

size_t WorkerPool::Drain(std::chrono::milliseconds timeout) {
  size_t dropped = 0;
  {
    MutexLock lock(mu_);
    draining_ = true;
    cv_.NotifyAll();
    if (!idle_cv_.WaitFor(lock, timeout, [&]() HIMM_REQUIRES(mu_) { return jobs_.empty(); })) {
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
  MutexLock lock(mu_);
  return jobs_.size();
}

void WorkerPool::Run() {
  while (true) {
    std::function<void()> job;
    {
      MutexLock lock(mu_);
      cv_.Wait(lock, [&]() HIMM_REQUIRES(mu_) { return draining_ || !jobs_.empty(); });
      if (jobs_.empty()) return;  // draining and nothing left
      job = std::move(jobs_.front());
      jobs_.pop_front();
      if (jobs_.empty()) idle_cv_.NotifyAll();
    }
    job();
  }
}

ServerInfo::Queue RequestQueue(const WorkerPool& pool) {
  return {"requests", static_cast<uint32_t>(pool.depth()), static_cast<uint32_t>(pool.capacity())};
}

}  // namespace himm::server
