#pragma once

// An exact top-k index of one embedding space: vectors in one contiguous float32 array,
// L2-normalised on insert so that the dot product is the cosine similarity, each tagged with
// what searches filter on. Ids are the SQLite rowids of the rows the vectors belong to, so an
// index position never stands for anything but its id.

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <unordered_map>
#include <vector>

#include "himm/common/status.h"

namespace himm::server {

struct VectorTags {
  std::string environment_id;
  std::string episode_id;
  int64_t stamp_ns = 0;
};

struct SearchFilter {
  std::optional<std::string> environment_id;
  std::optional<std::string> episode_id;
  std::optional<std::string> excluded_episode_id;
  int64_t from_ns = 0;  // 0 = unbounded
  int64_t to_ns = 0;    // 0 = unbounded
};

struct SearchHit {
  int64_t id = 0;
  float score = 0;  // cosine similarity
};

// Not thread-safe: guard it with a reader-writer lock when shared.
class ExactIndex {
 public:
  explicit ExactIndex(uint32_t dimension);

  uint32_t dimension() const { return dim_; }
  size_t size() const { return ids_.size(); }

  // Adds (or replaces) the vector of `id`. INVALID_ARGUMENT for a wrong size, a zero or a
  // non-finite vector.
  Status Add(int64_t id, std::span<const float> vector, const VectorTags& tags);
  // Removes `id`; false when it was not there. The last vector moves into its place.
  bool Remove(int64_t id);
  // The `k` most similar vectors passing `filter`, best first.
  std::vector<SearchHit> Search(std::span<const float> query, size_t k,
                                const SearchFilter& filter = {}) const;

 private:
  uint32_t Intern(const std::string& s);
  std::optional<uint32_t> Lookup(const std::string& s) const;

  uint32_t dim_;
  std::vector<float> data_;  // size() * dim_
  std::vector<int64_t> ids_;
  std::vector<uint32_t> environment_;  // interned
  std::vector<uint32_t> episode_;      // interned
  std::vector<int64_t> stamp_;
  std::unordered_map<int64_t, size_t> position_;
  std::unordered_map<std::string, uint32_t> strings_;
};

// Dot product of two float arrays, written so that the compiler vectorises it.
float Dot(const float* a, const float* b, size_t n);

}  // namespace himm::server
