#pragma once

// Helpers shared by the unit tests: temporary directories and valid sample observations.

#include <gtest/gtest.h>

#include <filesystem>
#include <opencv2/core.hpp>
#include <string>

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

// A valid w x h observation of `episode` at `step`: JPEG colour, 16-bit depth, one region.
Observation SampleObservation(const std::string& episode, uint32_t step, int w = 64, int h = 48);
Episode SampleEpisode(const std::string& id, const std::string& env = "env-a",
                      const std::string& robot = "robot-1");

}  // namespace himm::testing
