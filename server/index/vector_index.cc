#include "himm/server/vector_index.h"

#include <algorithm>
#include <cmath>
#include <queue>

namespace himm::server {

// Compiled for AVX2+FMA and for baseline x86-64; the loader picks what the CPU has. Not in
// sanitizer builds: the loader runs the clone resolver before ThreadSanitizer is set up, and
// the instrumented resolver crashes the program before main.
#ifndef HIMM_NO_IFUNC
__attribute__((target_clones("avx2,fma", "default")))
#endif
float Dot(const float* a, const float* b, size_t n) {
  // Eight independent partial sums: no reassociation is needed for the compiler to keep them
  // in vector registers.
  float acc[8] = {0, 0, 0, 0, 0, 0, 0, 0};
  size_t i = 0;
  for (; i + 8 <= n; i += 8) {
    for (size_t j = 0; j < 8; ++j) acc[j] += a[i + j] * b[i + j];
  }
  float sum = ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]));
  for (; i < n; ++i) sum += a[i] * b[i];
  return sum;
}

std::vector<float> Normalized(std::span<const float> v) {
  double norm = 0;
  for (float x : v) norm += static_cast<double>(x) * x;
  std::vector<float> out(v.begin(), v.end());
  if (norm > 0) {
    const auto inv = static_cast<float>(1.0 / std::sqrt(norm));
    for (float& x : out) x *= inv;
  }
  return out;
}

ExactIndex::ExactIndex(uint32_t dimension) : dim_(dimension) {}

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
    data_.resize(data_.size() + dim_);
  }
  for (uint32_t j = 0; j < dim_; ++j) data_[pos * dim_ + j] = v[j] * inv;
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
  if (pos != last) {
    std::copy_n(data_.begin() + static_cast<std::ptrdiff_t>(last * dim_), dim_,
                data_.begin() + static_cast<std::ptrdiff_t>(pos * dim_));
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
  data_.resize(data_.size() - dim_);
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

std::span<const float> ExactIndex::Vector(int64_t id) const {
  auto it = position_.find(id);
  if (it == position_.end()) return {};
  return {data_.data() + it->second * dim_, dim_};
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

std::vector<SearchHit> ExactIndex::Search(std::span<const float> query, size_t k,
                                          const SearchFilter& f) const {
  std::vector<SearchHit> out;
  if (query.size() != dim_ || k == 0 || ids_.empty()) return out;
  const Compiled c = Compile(f);
  if (c.nothing) return out;
  const bool unfiltered =
      !c.environment && c.episodes.empty() && !c.excluded && !c.from_ns && !c.to_ns;

  const std::vector<float> q = Normalized(query);
  if (std::all_of(q.begin(), q.end(), [](float x) { return x == 0; })) return out;

  auto worse = [](const SearchHit& a, const SearchHit& b) { return a.score > b.score; };
  std::priority_queue<SearchHit, std::vector<SearchHit>, decltype(worse)> best(worse);
  for (size_t i = 0; i < ids_.size(); ++i) {
    if (!unfiltered && !Passes(i, c)) continue;
    const float s = Dot(q.data(), data_.data() + i * dim_, dim_);
    if (best.size() < k) {
      best.push({ids_[i], s});
    } else if (s > best.top().score) {
      best.pop();
      best.push({ids_[i], s});
    }
  }
  out.resize(best.size());
  for (size_t i = out.size(); i-- > 0;) {
    out[i] = best.top();
    best.pop();
  }
  return out;
}

}  // namespace himm::server
