#include "himm/server/vector_index.h"

#include <algorithm>
#include <cmath>
#include <queue>

#if defined(__x86_64__)
#include <immintrin.h>
#endif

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

namespace {

int32_t DotInt8Portable(const int16_t* q, const int8_t* codes, size_t n) {
  int32_t sum = 0;
  for (size_t i = 0; i < n; ++i) sum += int32_t{q[i]} * int32_t{codes[i]};
  return sum;
}

void DotInt8RowsPortable(const int16_t* q, const int8_t* codes, size_t rows, size_t n,
                         int32_t* out) {
  for (size_t r = 0; r < rows; ++r) out[r] = DotInt8Portable(q, codes + r * n, n);
}

#if defined(__x86_64__)
__attribute__((target("avx2"))) int32_t HorizontalSum(__m256i v) {
  __m128i s = _mm_add_epi32(_mm256_castsi256_si128(v), _mm256_extracti128_si256(v, 1));
  s = _mm_add_epi32(s, _mm_shuffle_epi32(s, 0x4E));
  s = _mm_add_epi32(s, _mm_shuffle_epi32(s, 0xB1));
  return _mm_cvtsi128_si32(s);
}

__attribute__((target("avx2"))) __m256i Widened(const int8_t* codes) {
  return _mm256_cvtepi8_epi16(_mm_loadu_si128(reinterpret_cast<const __m128i*>(codes)));
}

// Four rows at a time, so that each load of the query serves four rows: 16 codes of each
// row widened to int16 (vpmovsxbw), multiplied with the query's int16 values and summed in
// pairs into int32 lanes (vpmaddwd), one accumulator per row.
__attribute__((target("avx2"))) void DotInt8RowsAvx2(const int16_t* q, const int8_t* codes,
                                                     size_t rows, size_t n, int32_t* out) {
  const size_t body = n / 16 * 16;
  size_t r = 0;
  for (; r + 4 <= rows; r += 4) {
    const int8_t* c = codes + r * n;
    __m256i a0 = _mm256_setzero_si256(), a1 = a0, a2 = a0, a3 = a0;
    // The four rows 16 rows ahead, a cache line per step (16 int8 steps of 4 rows are 64
    // bytes of codes): without it the scan is bound by DRAM latency, not by its bandwidth.
    const int8_t* ahead = c + 16 * n;
    for (size_t i = 0; i < body; i += 16) {
      _mm_prefetch(reinterpret_cast<const char*>(ahead + 4 * i), _MM_HINT_T0);
      const __m256i qv = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(q + i));
      a0 = _mm256_add_epi32(a0, _mm256_madd_epi16(Widened(c + i), qv));
      a1 = _mm256_add_epi32(a1, _mm256_madd_epi16(Widened(c + n + i), qv));
      a2 = _mm256_add_epi32(a2, _mm256_madd_epi16(Widened(c + 2 * n + i), qv));
      a3 = _mm256_add_epi32(a3, _mm256_madd_epi16(Widened(c + 3 * n + i), qv));
    }
    const __m256i sums[4] = {a0, a1, a2, a3};
    for (size_t k = 0; k < 4; ++k) {
      out[r + k] = HorizontalSum(sums[k]) + DotInt8Portable(q + body, c + k * n + body, n - body);
    }
  }
  DotInt8RowsPortable(q, codes + r * n, rows - r, n, out + r);
}
#endif

using DotInt8RowsKernel = void (*)(const int16_t*, const int8_t*, size_t, size_t, int32_t*);

DotInt8RowsKernel ChooseDotInt8Rows() {
#if defined(__x86_64__)
  if (__builtin_cpu_supports("avx2")) return DotInt8RowsAvx2;
#endif
  return DotInt8RowsPortable;
}

}  // namespace

void DotInt8Rows(const int16_t* q, const int8_t* codes, size_t rows, size_t n, int32_t* out) {
  static const DotInt8RowsKernel kernel = ChooseDotInt8Rows();
  kernel(q, codes, rows, n, out);
}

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
