#pragma once

// JSON renderings of domain types, the one form used by the recorded-episode format and by
// himmctl --json.

#include <nlohmann/json.hpp>

#include "himm/common/types.h"

namespace himm {

nlohmann::json ToJson(const Eigen::Vector3d& v);  // [x, y, z]
nlohmann::json ToJson(const Pose& pose);          // {position: [x,y,z], orientation: [x,y,z,w]}
nlohmann::json ToJson(const Intrinsics& k);
nlohmann::json ToJson(const Box3D& box);        // {min: [...], max: [...]}
nlohmann::json SuccessJson(Success s);          // true, false, or null when unknown
nlohmann::json ToJson(const Outcome& outcome);  // {success, reported_done, answer, path_length}
// The episode's fields of `form` (field::kFile: episode.json, the metadata, outcome and
// ground truth; field::kView: himmctl's, with the server's counters), as HIMM_EPISODE_FIELDS
// places them.
nlohmann::json ToJson(const Episode& episode, unsigned form = field::kFile);

// `j` as text (`indent` as nlohmann's dump takes it). Never throws on the text it holds: a
// string that is not UTF-8 is written with each bad byte replaced by U+FFFD, where
// nlohmann's own dump would throw type_error 316 and end the program.
std::string DumpJson(const nlohmann::json& j, int indent = -1);

}  // namespace himm
