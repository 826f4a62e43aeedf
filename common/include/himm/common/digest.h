#pragma once

// Content digests used to tell a re-sent request (same content: a duplicate) from a
// conflicting one (same key, other content). 64-bit FNV-1a over a canonical encoding of
// every field; not a cryptographic hash.

#include <cstddef>
#include <cstdint>
#include <string>

#include "himm/common/status.h"
#include "himm/common/types.h"

namespace himm {

inline constexpr uint64_t kFnvOffsetBasis = 0xcbf29ce484222325ULL;
// 64-bit FNV-1a of `n` bytes, continuing from `state` (chain calls to hash a stream).
uint64_t Fnv1a64(const void* data, size_t n, uint64_t state = kFnvOffsetBasis);
// 64-bit FNV-1a of a whole file (index snapshots carry it in their manifest). NOT_FOUND when
// it cannot be read.
Result<uint64_t> FileFnv1a64(const std::string& path);

uint64_t ContentDigest(const Observation& obs);
// Covers the fields HIMM_EPISODE_FIELDS marks field::kDigest: what a client sends to
// BeginEpisode (ids, task, instruction, split, start time, ground truth), not the outcome or
// the server-maintained counters.
uint64_t ContentDigest(const Episode& episode);
uint64_t ContentDigest(const Outcome& outcome);

}  // namespace himm
