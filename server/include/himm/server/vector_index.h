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
  std::vector<std::string> episode_ids;  // any of these; empty = any episode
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
  // Removes every vector of the episode and returns their ids.
  std::vector<int64_t> RemoveEpisode(const std::string& episode_id);
  // The `k` most similar vectors passing `filter`, best first.
  std::vector<SearchHit> Search(std::span<const float> query, size_t k,
                                const SearchFilter& filter = {}) const;
  // The hits (of any search) whose vectors are here and pass `filter`, in the same order.
  std::vector<SearchHit> Filter(std::vector<SearchHit> hits, const SearchFilter& filter) const;

  bool Contains(int64_t id) const { return position_.count(id) != 0; }
  // The tags `id` was added with; nullopt when absent.
  std::optional<VectorTags> Tags(int64_t id) const;
  // The stored (L2-normalised) vector of `id`; empty when absent. Invalidated by Add/Remove.
  std::span<const float> Vector(int64_t id) const;
  // Every id, in storage order.
  const std::vector<int64_t>& ids() const { return ids_; }

 private:
  // A filter with its strings resolved to interned numbers.
  struct Compiled {
    bool nothing = false;  // names a string this index never saw
    std::optional<uint32_t> environment;
    std::vector<uint32_t> episodes;
    std::optional<uint32_t> excluded;
    int64_t from_ns = 0, to_ns = 0;
  };
  Compiled Compile(const SearchFilter& f) const;
  bool Passes(size_t pos, const Compiled& c) const;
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
  std::vector<std::string> names_;  // interned number -> string
};

// `v` scaled to unit length (a zero vector stays zero).
std::vector<float> Normalized(std::span<const float> v);

// Dot product of two float arrays, written so that the compiler vectorises it.
float Dot(const float* a, const float* b, size_t n);

}  // namespace himm::server
