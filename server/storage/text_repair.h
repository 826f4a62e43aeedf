#pragma once

// Stored text is UTF-8 without NUL characters: the edge refuses anything else, and these
// functions find and mend what a store written before that check may hold.

#include <sqlite3.h>

#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "himm/common/status.h"
#include "sqlite.h"

namespace himm::server {

// Registers the SQL functions himm_text_problem(x) (NULL when x is not text or is UTF-8
// without NUL, else what is wrong) and himm_repair_text(x) (x with each ill-formed part and
// each NUL replaced by U+FFFD) on `db`.
void RegisterTextFunctions(sqlite3* db);

// A rule body's (when, then) and a step log's text, read without protobuf's own UTF-8 check
// (which logs an error of its own): nullopt when the blob does not parse or its text is not
// UTF-8 without NUL.
std::optional<std::pair<std::string, std::string>> ParseRuleBody(const std::vector<uint8_t>& blob);
std::optional<std::string> ParseStepLog(const std::vector<uint8_t>& blob);

// Rewrites every TEXT column value that is not UTF-8 (or holds a NUL) and every rule body
// and step log whose strings are not, replacing the bad bytes with U+FFFD, and logs what it
// mended. A value whose repair would collide with a unique one, and a blob that does not
// parse at all, stay as they are: CheckStoredText reports them; reads skip such a rule and
// fail on such an observation alone.
Status RepairStoredText(Connection& conn);

// "ok", or what is wrong with the stored text: "episodes.instruction: 2 values are not UTF-8
// or hold NUL; rules.body of 'rule-3f2a' does not parse (reads skip it)".
Result<std::string> CheckStoredText(Connection& conn);

}  // namespace himm::server
