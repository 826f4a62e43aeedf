#pragma once

// Numbers and times as the texts people read show them: reasons in replies, logs, tables;
// and the UTF-8 rule every stored text follows.

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace himm {

// `v` with `digits` digits after the point ("0.75").
std::string Fixed(double v, int digits = 2);

// `words` separated by single spaces ("red leather").
std::string JoinWords(const std::vector<std::string>& words);

// A UNIX time in nanoseconds as UTC, to the second ("2026-12-17T09:30:00Z"); "-" for 0.
std::string FormatUtc(int64_t unix_ns);

// Where `text` stops being well-formed UTF-8 (RFC 3629: no overlong forms, no surrogates,
// nothing past U+10FFFF, no sequence cut short): the offset of the first byte of the first
// ill-formed sequence, or nullopt when all of it is UTF-8. NUL is a character like any other
// here; callers that refuse it check for it themselves.
std::optional<size_t> FirstInvalidUtf8(std::string_view text);

// `text` with each maximal ill-formed subsequence replaced by U+FFFD (the Unicode standard's
// "substitution of maximal subparts"), and each NUL too when `replace_nul`.
std::string RepairUtf8(std::string_view text, bool replace_nul = false);

// Why `text` cannot be stored as text: "holds a NUL character at byte 3" or "is not UTF-8:
// byte 0xff at offset 5"; nullopt when it can.
std::optional<std::string> TextProblem(std::string_view text);

// `text` quoted for a message or a log line: in single quotes, control characters, quotes,
// backslashes and bytes that are not UTF-8 as \xNN, cut to `max_bytes` with "..." after.
std::string Printable(std::string_view text, size_t max_bytes = 64);

}  // namespace himm
