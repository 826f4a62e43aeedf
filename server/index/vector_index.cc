#include "himm/server/vector_index.h"

#include <algorithm>
#include <cmath>
#include <queue>

namespace himm::server {

std::string_view PrecisionName(Precision p) { return p == Precision::kInt8 ? "int8" : "f32"; }

size_t BytesPerVector(Precision p, uint32_t dimension) {
  return p == Precision::kInt8 ? dimension + sizeof(float) : dimension * sizeof(float);
}

namespace {

constexpr float kCodeMax = 127.0f;
constexpr size_t kBlockRows = 64;  // rows scored per kernel call

// The scale that maps `v`'s largest magnitude to 127 (1 for a zero vector).
float CodeScale(std::span<const float> v) {
  float max = 0;
  for (float x : v) max = std::max(max, std::fabs(x));
  return max > 0 ? max / kCodeMax : 1.0f;
}

}  // namespace

ExactIndex::ExactIndex(uint32_t dimension, Precision precision)
    : dim_(dimension), precision_(precision) {}

uint32_t ExactIndex::Intern(const std::string& s) {
  auto [it, inserted] = strings_.emplace(s, static_cast<uint32_t>(strings_.size()));
  if (inserted) names_.push_back(s);
  return it->second;
}

std::optional<uint32_t> ExactIndex::Lookup(const std::string& s) const {
  auto it = strings_.find(s);
  if (it == strings_.end()) return std::nullopt;
  return it->second;
}

Status ExactIndex::Add(int64_t id, std::span<const float> v, const VectorTags& tags) {
  if (v.size() != dim_) {
    return Status::InvalidArgument("vector has " + std::to_string(v.size()) +
                                   " values, the index " + std::to_string(dim_));
  }
  double norm = 0;
  for (float x : v) {
    if (!std::isfinite(x)) return Status::InvalidArgument("vector has a non-finite value");
    norm += static_cast<double>(x) * x;
  }
  if (norm <= 0) return Status::InvalidArgument("vector is zero");
  const float inv = static_cast<float>(1.0 / std::sqrt(norm));
  size_t pos;
  if (auto it = position_.find(id); it != position_.end()) {
    pos = it->second;
  } else {
    pos = ids_.size();
    position_[id] = pos;
    ids_.push_back(id);
    environment_.push_back(0);
    episode_.push_back(0);
    stamp_.push_back(0);
    if (precision_ == Precision::kInt8) {
      codes_.resize(codes_.size() + dim_);
      scales_.push_back(0);
    } else {
      data_.resize(data_.size() + dim_);
    }
  }
  if (precision_ == Precision::kInt8) {
    std::vector<float> unit(v.begin(), v.end());
    for (float& x : unit) x *= inv;
    const float scale = CodeScale(unit);
    scales_[pos] = scale;
    for (uint32_t j = 0; j < dim_; ++j) {
      codes_[pos * dim_ + j] = static_cast<int8_t>(std::lrint(unit[j] / scale));
    }
  } else {
    for (uint32_t j = 0; j < dim_; ++j) data_[pos * dim_ + j] = v[j] * inv;
  }
  environment_[pos] = Intern(tags.environment_id);
  episode_[pos] = Intern(tags.episode_id);
  stamp_[pos] = tags.stamp_ns;
  return Status::Ok();
}

bool ExactIndex::Remove(int64_t id) {
  auto it = position_.find(id);
  if (it == position_.end()) return false;
  const size_t pos = it->second, last = ids_.size() - 1;
  position_.erase(it);
  auto move_last = [&](auto& values) {
    if (pos != last) {
      std::copy_n(values.begin() + static_cast<std::ptrdiff_t>(last * dim_), dim_,
                  values.begin() + static_cast<std::ptrdiff_t>(pos * dim_));
    }
    values.erase(values.end() - static_cast<std::ptrdiff_t>(dim_), values.end());
  };
  if (precision_ == Precision::kInt8) {
    if (pos != last) scales_[pos] = scales_[last];
    scales_.pop_back();
    move_last(codes_);
  } else {
    move_last(data_);
  }
  if (pos != last) {
    ids_[pos] = ids_[last];
    environment_[pos] = environment_[last];
    episode_[pos] = episode_[last];
    stamp_[pos] = stamp_[last];
    position_[ids_[pos]] = pos;
  }
  ids_.pop_back();
  environment_.pop_back();
  episode_.pop_back();
  stamp_.pop_back();
  return true;
}

std::vector<int64_t> ExactIndex::RemoveEpisode(const std::string& episode_id) {
  std::vector<int64_t> removed;
  const auto episode = Lookup(episode_id);
  if (!episode) return removed;
  for (size_t i = 0; i < ids_.size(); ++i) {
    if (episode_[i] == *episode) removed.push_back(ids_[i]);
  }
  for (int64_t id : removed) Remove(id);
  return removed;
}

std::vector<float> ExactIndex::Vector(int64_t id) const {
  auto it = position_.find(id);
  if (it == position_.end()) return {};
  const size_t at = it->second * dim_;
  if (precision_ == Precision::kFloat32) {
    return {data_.begin() + static_cast<std::ptrdiff_t>(at),
            data_.begin() + static_cast<std::ptrdiff_t>(at + dim_)};
  }
  std::vector<float> out(dim_);
  for (uint32_t j = 0; j < dim_; ++j) out[j] = codes_[at + j] * scales_[it->second];
  return out;
}

std::optional<VectorTags> ExactIndex::Tags(int64_t id) const {
  auto it = position_.find(id);
  if (it == position_.end()) return std::nullopt;
  const size_t pos = it->second;
  return VectorTags{names_[environment_[pos]], names_[episode_[pos]], stamp_[pos]};
}

ExactIndex::Compiled ExactIndex::Compile(const SearchFilter& f) const {
  // Filters on strings the index never saw match nothing (or, for exclusions, everything).
  Compiled c;
  c.from_ns = f.from_ns;
  c.to_ns = f.to_ns;
  if (f.environment_id) {
    c.environment = Lookup(*f.environment_id);
    if (!c.environment) c.nothing = true;
  }
  for (const std::string& e : f.episode_ids) {
    if (auto n = Lookup(e)) c.episodes.push_back(*n);
  }
  if (!f.episode_ids.empty() && c.episodes.empty()) c.nothing = true;
  if (f.excluded_episode_id) c.excluded = Lookup(*f.excluded_episode_id);
  return c;
}

bool ExactIndex::Passes(size_t i, const Compiled& c) const {
  if (c.environment && environment_[i] != *c.environment) return false;
  if (!c.episodes.empty() &&
      std::find(c.episodes.begin(), c.episodes.end(), episode_[i]) == c.episodes.end()) {
    return false;
  }
  if (c.excluded && episode_[i] == *c.excluded) return false;
  return !(c.from_ns && stamp_[i] < c.from_ns) && !(c.to_ns && stamp_[i] > c.to_ns);
}

std::vector<SearchHit> ExactIndex::Filter(std::vector<SearchHit> hits,
                                          const SearchFilter& filter) const {
  const Compiled c = Compile(filter);
  if (c.nothing) return {};
  std::erase_if(hits, [&](const SearchHit& h) {
    auto it = position_.find(h.id);
    return it == position_.end() || !Passes(it->second, c);
  });
  return hits;
}

// `score(begin, rows, out)` writes the scores of rows [begin, begin + rows), at most
// kBlockRows at a time: unfiltered searches score whole blocks, filtered ones only the rows
// that pass.
template <typename Score>
std::vector<SearchHit> ExactIndex::TopK(size_t k, const Compiled& c, Score score) const {
  const bool unfiltered =
      !c.environment && c.episodes.empty() && !c.excluded && !c.from_ns && !c.to_ns;
  auto worse = [](const SearchHit& a, const SearchHit& b) { return a.score > b.score; };
  std::priority_queue<SearchHit, std::vector<SearchHit>, decltype(worse)> best(worse);
  auto offer = [&](size_t i, float s) {
    if (best.size() < k) {
      best.push({ids_[i], s});
    } else if (s > best.top().score) {
      best.pop();
      best.push({ids_[i], s});
    }
  };
  float scores[kBlockRows];
  for (size_t begin = 0; begin < ids_.size(); begin += kBlockRows) {
    const size_t rows = std::min(kBlockRows, ids_.size() - begin);
    if (unfiltered) {
      score(begin, rows, scores);
      for (size_t r = 0; r < rows; ++r) offer(begin + r, scores[r]);
      continue;
    }
    for (size_t i = begin; i < begin + rows; ++i) {
      if (!Passes(i, c)) continue;
      score(i, 1, scores);
      offer(i, scores[0]);
    }
  }
  std::vector<SearchHit> out(best.size());
  for (size_t i = out.size(); i-- > 0;) {
    out[i] = best.top();
    best.pop();
  }
  return out;
}

std::vector<SearchHit> ExactIndex::Search(std::span<const float> query, size_t k,
                                          const SearchFilter& f) const {
  if (query.size() != dim_ || k == 0 || ids_.empty()) return {};
  const Compiled c = Compile(f);
  if (c.nothing) return {};
  const std::vector<float> q = Normalized(query);
  if (std::all_of(q.begin(), q.end(), [](float x) { return x == 0; })) return {};
  if (precision_ == Precision::kFloat32) {
    return TopK(k, c, [&](size_t begin, size_t rows, float* out) {
      for (size_t r = 0; r < rows; ++r) {
        out[r] = Dot(q.data(), data_.data() + (begin + r) * dim_, dim_);
      }
    });
  }
  // The query is quantised as the vectors are, but to int16 values, as fine as int32 sums of
  // `dim_` products allow (15 bits up to 520 dimensions): next to the codes' 8 bits it loses
  // nothing, and the kernel needs no widening of it.
  const double q_levels = std::min(32512.0, std::floor(2147483647.0 / (kCodeMax * dim_)));
  const float q_scale = CodeScale(q) * kCodeMax / static_cast<float>(q_levels);
  std::vector<int16_t> q16(dim_);
  for (uint32_t j = 0; j < dim_; ++j) q16[j] = static_cast<int16_t>(std::lrint(q[j] / q_scale));
  return TopK(k, c, [&](size_t begin, size_t rows, float* out) {
    int32_t dots[kBlockRows];
    DotInt8Rows(q16.data(), codes_.data() + begin * dim_, rows, dim_, dots);
    for (size_t r = 0; r < rows; ++r) {
      out[r] = static_cast<float>(dots[r]) * (scales_[begin + r] * q_scale);
    }
  });
}

}  // namespace himm::server
