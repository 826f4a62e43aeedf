#pragma once

// The rows of one observation (private to himm_store): the observations row, its images,
// its global embedding and its regions, written and read as one.

#include <cstdint>
#include <vector>

#include "himm/common/service_types.h"
#include "sql.h"

namespace himm::server {

// Columns read by ReadObservationRow; ?3 says whether image payloads come along. Callers
// append their WHERE clause.
extern const char* const kObservationSelect;

// Inserts the observation's rows under `episode_row`, with its content digest and step log
// blob. Returns the new observation's id.
Result<int64_t> InsertObservation(Connection& c, int64_t episode_row, const Observation& o,
                                  int64_t digest, const std::vector<uint8_t>& log_blob);

// Inserts `regions` of observation `obs_id` at indices first_idx, first_idx + 1, ...
Status InsertRegions(Connection& c, int64_t obs_id, int64_t first_idx,
                     const std::vector<Region>& regions);

// Reads the current row of a kObservationSelect statement, with its regions, and resets it.
Result<StoredObservation> ReadObservationRow(Connection& c, Statement& row, bool include_images);

}  // namespace himm::server
