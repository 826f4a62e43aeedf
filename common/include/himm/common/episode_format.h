#pragma once

// The recorded-episode directory format (docs/episode-format.md):
//   DIR/episode.json          metadata, intrinsics, per-step poses, regions, embeddings
//   DIR/rgb/NNNNNN.jpg|png    colour images
//   DIR/depth/NNNNNN.png|f32  depth (16-bit PNG in millimetres, or raw float32 metres)
//   DIR/masks/NNNNNN_RR.png   optional region masks
// Images are copied byte for byte, so an ingest followed by an export is lossless.

#include <filesystem>
#include <memory>
#include <vector>

#include "himm/common/status.h"
#include "himm/common/types.h"

namespace himm {

inline constexpr std::string_view kEpisodeFormatVersion = "himm-episode/1";

// Reads a recorded episode one step at a time, so that a long recording never sits in
// memory whole. Not thread-safe.
class EpisodeReader {
 public:
  // Parses DIR/episode.json. Fails with NOT_FOUND when it is missing and INVALID_ARGUMENT
  // (naming the JSON path) when it is malformed.
  static Result<std::unique_ptr<EpisodeReader>> Open(const std::filesystem::path& dir);
  ~EpisodeReader();

  const Episode& episode() const;
  const std::vector<EmbeddingSpace>& embedding_spaces() const;
  size_t step_count() const;
  // Loads step `index` (0-based position in the file) with its image files.
  Result<Observation> LoadStep(size_t index) const;

 private:
  struct Impl;
  explicit EpisodeReader(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// Writes a recorded episode: images as they are added, episode.json on Finish() (through a
// temporary file and a rename, so a half-written export is never mistaken for a whole one).
// Not thread-safe.
class EpisodeWriter {
 public:
  // Creates DIR (which must be absent or empty) and its subdirectories.
  static Result<std::unique_ptr<EpisodeWriter>> Create(const std::filesystem::path& dir,
                                                       const Episode& episode);
  ~EpisodeWriter();

  void SetEmbeddingSpaces(std::vector<EmbeddingSpace> spaces);
  Status AddStep(const Observation& obs);
  Status Finish();

 private:
  struct Impl;
  explicit EpisodeWriter(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// Reads a whole file into memory; NOT_FOUND or INTERNAL on failure.
Result<std::vector<uint8_t>> ReadFileBytes(const std::filesystem::path& path);
// Reads the file a recording names at `relative` (`field` says where): INVALID_ARGUMENT when
// the path is absolute, climbs with "..", or leads out of `dir` through a symbolic link.
Result<std::vector<uint8_t>> ReadRecordingFile(const std::filesystem::path& dir,
                                               const std::string& relative,
                                               const std::string& field);
// Writes bytes to a file, replacing it; FAILED_PRECONDITION naming the path and the system's
// reason ("No such file or directory") when it cannot.
Status WriteFileBytes(const std::filesystem::path& path, const std::vector<uint8_t>& bytes);

}  // namespace himm
