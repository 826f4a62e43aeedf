#pragma once

// Instruction decomposition (HIMM, "Semantic and Physical Space"): an instruction or question
// becomes a target object, relative objects and relative areas, each of which is embedded and
// queried against region embeddings. This is the built-in parser, used when no LLM is
// configured. Its rules, in order:
//
//  1. Lower-case; clauses split at punctuation; the first clause describes the target.
//  2. Relative areas: room and floor words anywhere ("kitchen", "living room", "upstairs").
//  3. Functional questions ("where can I brush my teeth?") map the activity to the object that
//     serves it (sink), from a small table.
//  4. Otherwise the leading question words are dropped ("what color is", "where are", "is
//     there", "what type of"); the noun phrase that follows, up to a verb or a spatial relation
//     ("to the left of", "above", "on", "near", ...), is the target. Determiners are dropped;
//     colour, material and size words become attributes.
//  5. Noun phrases after spatial relations are relative objects.
//  6. When the target is missing or generic ("object", "thing") — "what is to the left of the
//     bed?" — the first relative object becomes the target: it is what the robot must find.

#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "himm/common/labels.h"
#include "himm/common/service_types.h"

namespace himm::server {

Decomposition DecomposeInstruction(std::string_view text);
// Whether `phrase` (lower case) names an area, not an object: "kitchen", "living room".
bool IsArea(std::string_view phrase);

}  // namespace himm::server
