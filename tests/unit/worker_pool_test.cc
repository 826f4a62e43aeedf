#include "himm/server/worker_pool.h"

#include <gtest/gtest.h>

#include <atomic>
#include <future>

namespace himm::server {
namespace worker_pool_test {
namespace {

TEST(WorkerPoolTest, RefusesWorkBeyondItsQueue) {
  WorkerPool pool(1, 2);
  std::promise<void> release;
  std::shared_future<void> gate = release.get_future().share();
  std::atomic<int> ran{0};
  auto blocked = [&] {
    gate.wait();
    ++ran;
  };
  ASSERT_TRUE(pool.TrySubmit(blocked));  // taken by the thread (or queued)
  // Wait until the thread holds the first job, so the queue is empty again.
  while (pool.depth() != 0) std::this_thread::yield();
  EXPECT_TRUE(pool.TrySubmit(blocked));
  EXPECT_TRUE(pool.TrySubmit(blocked));
  EXPECT_FALSE(pool.TrySubmit(blocked)) << "queue of 2 accepted a third waiting job";
  EXPECT_EQ(pool.depth(), 2u);
  release.set_value();
  EXPECT_EQ(pool.Drain(), 0u);
  EXPECT_EQ(ran.load(), 3);
  EXPECT_FALSE(pool.TrySubmit([] {})) << "a drained pool accepted work";
}

TEST(WorkerPoolTest, DrainDropsWhatItCannotFinishInTime) {
  WorkerPool pool(1, 10);
  std::promise<void> release;
  std::shared_future<void> gate = release.get_future().share();
  ASSERT_TRUE(pool.TrySubmit([gate] { gate.wait(); }));
  while (pool.depth() != 0) std::this_thread::yield();
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(pool.TrySubmit([] {}));
  auto drained =
      std::async(std::launch::async, [&] { return pool.Drain(std::chrono::milliseconds(50)); });
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  release.set_value();
  EXPECT_EQ(drained.get(), 3u);
}

}  // namespace
}  // namespace worker_pool_test
}  // namespace himm::server
