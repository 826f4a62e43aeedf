#pragma once

// JSON and text renderings of himm records for himmctl output.

#include <nlohmann/json.hpp>
#include <string>

#include "himm/client/client.h"
#include "himm/common/json_codec.h"
#include "himm/common/service_types.h"
#include "himm/common/text.h"
#include "himm/common/types.h"

namespace himm::ctl {

nlohmann::json EpisodeJson(const Episode& e);
// Image payloads appear as their encoding and size only.
nlohmann::json ObservationJson(int64_t observation_id, const Observation& o);
nlohmann::json ServerInfoJson(const ServerInfo& s);

// "a, b, c", or "-" for none.
std::string JoinOrDash(const std::vector<std::string>& v);
nlohmann::json DecompositionJson(const Decomposition& d);
// "target: fridge   attributes: -   relative objects: -   relative areas: kitchen\n".
std::string DecompositionText(const Decomposition& d);
nlohmann::json EvidenceJson(const Evidence& e);
nlohmann::json EvidenceJson(const std::vector<Evidence>& evidence);
// A line per piece of evidence memory no longer trusts, with the reason; empty for none.
std::string StaleText(const std::vector<Evidence>& stale);
// An object instance with its state (himmctl objects, and the evidence that names one).
nlohmann::json ObjectJson(const ObjectReport& r);
// A 3D box's centre as "(1.20, 0.50, 0.40)".
std::string CentreText(const Box3D& b);
// [{id, x, y, cells}], and a line per frontier ("  frontier 3    at (1.20, 0.50)  42 cells").
nlohmann::json FrontiersJson(const std::vector<Frontier>& frontiers);
std::string FrontierLines(const std::vector<Frontier>& frontiers);

// "12.3 MiB".
std::string FormatBytes(uint64_t bytes);
// Parses "2026-12-13T05:40:01Z", "2026-12-13" or a UNIX time in seconds into ns.
Result<int64_t> ParseTime(const std::string& text);

// A rule as himmctl prints and exports it.
nlohmann::json RuleJson(const Rule& r);
// The export format is RuleJson's; embeddings are not exported (each server embeds the
// questions in its own rule space on import). `index` names the rule in errors.
Result<Rule> RuleFromJson(const nlohmann::json& j, size_t index);
// "r-1  select_frontier  support 2 ..." and the rule's text on a second line.
std::string RuleLine(const Rule& r);
// A map's geometry and frontiers (not its cells).
nlohmann::json MapJson(const MapView& m);
nlohmann::json RecallJson(const RecallResult& r);
std::string RecallText(const RecallResult& r);

}  // namespace himm::ctl
