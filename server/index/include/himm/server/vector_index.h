#pragma once

// An exact top-k index of one embedding space: vectors in one contiguous array, L2-normalised
// on insert so that the dot product is the cosine similarity, each tagged with what searches
// filter on. Ids are the SQLite rowids of the rows the vectors belong to, so an index position
// never stands for anything but its id.
//
// Vectors are held as float32, or as int8 codes with one scale per vector (a quarter of the
// bytes to hold and to stream per search). An int8 search ranks by the codes' dot product,
// which is within about 1 % of the cosine: callers that need the exact order ask for more
// candidates than they keep and re-rank them on the float32 originals (SemanticIndex reads
// those from the store; see Rescore).

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "himm/common/status.h"
#include "himm/server/vector_math.h"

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

enum class Precision { kFloat32, kInt8 };

// "f32" or "int8".
std::string_view PrecisionName(Precision p);
// Bytes an index of `p` holds per vector of `dimension` (its values and its scale).
size_t BytesPerVector(Precision p, uint32_t dimension);

// Not thread-safe: guard it with a reader-writer lock when shared.
class ExactIndex {
 public:
  explicit ExactIndex(uint32_t dimension, Precision precision = Precision::kFloat32);

  uint32_t dimension() const { return dim_; }
  Precision precision() const { return precision_; }
  size_t size() const { return ids_.size(); }

  // Adds (or replaces) the vector of `id`. INVALID_ARGUMENT for a wrong size, a zero or a
  // non-finite vector.
  Status Add(int64_t id, std::span<const float> vector, const VectorTags& tags);
  // Removes `id`; false when it was not there. The last vector moves into its place.
  bool Remove(int64_t id);
  // Removes every vector of the episode and returns their ids.
  std::vector<int64_t> RemoveEpisode(const std::string& episode_id);
  // The `k` most similar vectors passing `filter`, best first (at int8, by the codes).
  std::vector<SearchHit> Search(std::span<const float> query, size_t k,
                                const SearchFilter& filter = {}) const;
  // The hits (of any search) whose vectors are here and pass `filter`, in the same order.
  std::vector<SearchHit> Filter(std::vector<SearchHit> hits, const SearchFilter& filter) const;

  bool Contains(int64_t id) const { return position_.count(id) != 0; }
  // The tags `id` was added with; nullopt when absent.
  std::optional<VectorTags> Tags(int64_t id) const;
  // The stored (L2-normalised) vector of `id`, decoded from its codes at int8; empty when
  // absent.
  std::vector<float> Vector(int64_t id) const;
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

  template <typename Score>
  std::vector<SearchHit> TopK(size_t k, const Compiled& c, Score score) const;

  uint32_t dim_;
  Precision precision_;
  std::vector<float> data_;    // size() * dim_ at float32
  std::vector<int8_t> codes_;  // size() * dim_ at int8: round(x / scale)
  std::vector<float> scales_;  // at int8: x = code * scale
  std::vector<int64_t> ids_;
  std::vector<uint32_t> environment_;  // interned
  std::vector<uint32_t> episode_;      // interned
  std::vector<int64_t> stamp_;
  std::unordered_map<int64_t, size_t> position_;
  std::unordered_map<std::string, uint32_t> strings_;
  std::vector<std::string> names_;  // interned number -> string
};

// `hits` (candidates of an int8 search, by id) scored again on `originals` (id -> the
// float32 vector as stored; hits without one are dropped) against the normalised `query`, the
// best `k` of them, best first.
template <typename Originals>
std::vector<SearchHit> Rescore(std::span<const float> query, const std::vector<SearchHit>& hits,
                               size_t k, Originals&& originals);

template <typename Originals>
std::vector<SearchHit> Rescore(std::span<const float> query, const std::vector<SearchHit>& hits,
                               size_t k, Originals&& originals) {
  std::vector<SearchHit> out;
  out.reserve(hits.size());
  for (const SearchHit& h : hits) {
    const std::span<const float> v = originals(h.id);
    if (v.size() != query.size()) continue;
    double norm = 0;
    for (float x : v) norm += static_cast<double>(x) * x;
    if (!(norm > 0)) continue;
    const double dot = Dot(query.data(), v.data(), v.size());
    out.push_back({h.id, static_cast<float>(dot / std::sqrt(norm))});
  }
  std::sort(out.begin(), out.end(), [](const SearchHit& a, const SearchHit& b) {
    return a.score != b.score ? a.score > b.score : a.id < b.id;
  });
  if (out.size() > k) out.resize(k);
  return out;
}

}  // namespace himm::server
