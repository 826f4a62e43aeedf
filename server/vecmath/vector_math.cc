#include "himm/server/vector_math.h"

#include <cmath>

#if defined(__x86_64__)
#include <immintrin.h>
#endif

namespace himm::server {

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

}  // namespace himm::server
