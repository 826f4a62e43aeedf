#pragma once

// Helpers shared by the unit tests: temporary directories and valid sample observations.

#include <gtest/gtest.h>

#include <atomic>
#include <filesystem>
#include <opencv2/core.hpp>
#include <string>

#include "himm/common/clock.h"
#include "himm/common/image_codec.h"
#include "himm/common/types.h"

namespace himm::testing {

// A fresh directory under the system temp dir, removed with the object.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  const std::filesystem::path& path() const { return path_; }
  std::string file(const std::string& name) const { return (path_ / name).string(); }

 private:
  std::filesystem::path path_;
};

// A clock that moves only when told to; both readings advance together.
class FakeClock final : public Clock {
 public:
  explicit FakeClock(int64_t now_ns = 1'700'000'000'000'000'000) : now_ns_(now_ns) {}
  int64_t NowNs() const override { return now_ns_.load(); }
  int64_t MonotonicNs() const override { return now_ns_.load() - kMonotonicOffset; }
  void Advance(int64_t ns) { now_ns_ += ns; }

 private:
  static constexpr int64_t kMonotonicOffset = 1'000'000'000'000'000'000;
  std::atomic<int64_t> now_ns_;
};

// A valid w x h observation of `episode` at `step`: JPEG colour, 16-bit depth, one region.
Observation SampleObservation(const std::string& episode, uint32_t step, int w = 64, int h = 48);
Episode SampleEpisode(const std::string& id, const std::string& env = "env-a",
                      const std::string& robot = "robot-1");

}  // namespace himm::testing
