#pragma once

// Detector labels as memory reads them: a category and the attribute words before it
// ("red leather armchair"). The goal query, object instances and the semantic memory all
// split labels this way.

#include <cstdint>
#include <map>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace himm {

// A detector label split into its category and the attribute words it carries ("Red
// armchair" -> "armchair", {"red"}): colours and materials, lower case.
std::pair<std::string, std::vector<std::string>> SplitLabel(std::string_view label);

// Whether attribute sets (sorted, as SplitLabel gives them) may describe one object: either
// says nothing, or one includes the other ("red" and "red leather" may; "red" and "blue" may
// not).
bool AttributesAgree(const std::vector<std::string>& a, const std::vector<std::string>& b);

// How many sightings of an object read each set of attributes (sorted, as SplitLabel gives
// them); sightings that read none do not vote.
using AttributeVotes = std::map<std::vector<std::string>, uint32_t>;

// Counts one sighting's reading `read` in `votes` and returns the attributes most sightings
// read; on a tie `current` stays (so the order sightings are counted in decides ties the same
// way wherever they are counted).
std::vector<std::string> VoteAttributes(AttributeVotes& votes, const std::vector<std::string>& read,
                                        const std::vector<std::string>& current);

}  // namespace himm
