#pragma once

// Numbers and times as the texts people read show them: reasons in replies, logs, tables.

#include <cstdint>
#include <string>
#include <vector>

namespace himm {

// `v` with `digits` digits after the point ("0.75").
std::string Fixed(double v, int digits = 2);

// `words` separated by single spaces ("red leather").
std::string JoinWords(const std::vector<std::string>& words);

// A UNIX time in nanoseconds as UTC, to the second ("2026-12-17T09:30:00Z"); "-" for 0.
std::string FormatUtc(int64_t unix_ns);

}  // namespace himm
