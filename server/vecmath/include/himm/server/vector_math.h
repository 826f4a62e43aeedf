#pragma once

// The vector arithmetic the embedders and the index share: cosine-ready normalisation and the
// dot products of the exact scan (float32, and int8 codes against an int16 query). Compiled at
// -O3 with a vectorised kernel per CPU (AVX2 where the CPU has it), and depends on nothing.

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace himm::server {

// `v` scaled to unit length (a zero vector stays zero).
std::vector<float> Normalized(std::span<const float> v);

// Dot product of two float arrays, written so that the compiler vectorises it.
float Dot(const float* a, const float* b, size_t n);
// Dot products of int16 query values `q` with `rows` rows of `n` int8 codes each, in int32
// (the caller keeps n * max|q| * 127 below 2^31); AVX2 where the CPU has it.
void DotInt8Rows(const int16_t* q, const int8_t* codes, size_t rows, size_t n, int32_t* out);

}  // namespace himm::server
