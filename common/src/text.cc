#include "himm/common/text.h"

#include <cstdio>
#include <cstring>
#include <ctime>

namespace himm {

std::string Fixed(double v, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

std::string JoinWords(const std::vector<std::string>& words) {
  std::string out;
  for (const std::string& w : words) out += (out.empty() ? "" : " ") + w;
  return out;
}

std::string FormatUtc(int64_t unix_ns) {
  if (unix_ns == 0) return "-";
  const time_t secs = static_cast<time_t>(unix_ns / 1000000000);
  std::tm tm{};
  gmtime_r(&secs, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

namespace {

// The length of the well-formed UTF-8 sequence at `s[i]`, or 0 when none starts there; with
// 0, `*maximal` is the length of the maximal ill-formed subpart to replace (at least 1).
size_t SequenceAt(std::string_view s, size_t i, size_t* maximal) {
  const auto byte = [&](size_t k) { return static_cast<uint8_t>(s[k]); };
  const uint8_t b0 = byte(i);
  *maximal = 1;
  if (b0 < 0x80) return 1;
  size_t need = 0;
  uint8_t lo = 0x80, hi = 0xBF;  // the range of the second byte (Unicode table 3-7)
  if (b0 >= 0xC2 && b0 <= 0xDF) {
    need = 1;
  } else if (b0 >= 0xE0 && b0 <= 0xEF) {
    need = 2;
    if (b0 == 0xE0) lo = 0xA0;
    if (b0 == 0xED) hi = 0x9F;  // no surrogates
  } else if (b0 >= 0xF0 && b0 <= 0xF4) {
    need = 3;
    if (b0 == 0xF0) lo = 0x90;
    if (b0 == 0xF4) hi = 0x8F;  // nothing past U+10FFFF
  } else {
    return 0;
  }
  for (size_t k = 1; k <= need; ++k) {
    if (i + k >= s.size()) return 0;
    const uint8_t b = byte(i + k);
    const bool in_range = k == 1 ? (b >= lo && b <= hi) : (b >= 0x80 && b <= 0xBF);
    if (!in_range) return 0;
    *maximal = k + 1;
  }
  return need + 1;
}

}  // namespace

std::optional<size_t> FirstInvalidUtf8(std::string_view text) {
  size_t i = 0;
  while (i < text.size()) {
    // ASCII eight bytes at a time: most text is.
    while (i + 8 <= text.size()) {
      uint64_t word;
      std::memcpy(&word, text.data() + i, 8);
      if ((word & 0x8080808080808080ull) != 0) break;
      i += 8;
    }
    if (i >= text.size()) break;
    size_t maximal = 0;
    const size_t n = SequenceAt(text, i, &maximal);
    if (n == 0) return i;
    i += n;
  }
  return std::nullopt;
}

std::string RepairUtf8(std::string_view text, bool replace_nul) {
  static constexpr std::string_view kReplacement = "\xEF\xBF\xBD";  // U+FFFD
  std::string out;
  out.reserve(text.size());
  size_t i = 0;
  while (i < text.size()) {
    size_t maximal = 0;
    const size_t n = SequenceAt(text, i, &maximal);
    if (n == 0) {
      out += kReplacement;
      i += maximal;
    } else if (replace_nul && text[i] == '\0') {
      out += kReplacement;
      ++i;
    } else {
      out.append(text, i, n);
      i += n;
    }
  }
  return out;
}

std::optional<std::string> TextProblem(std::string_view text) {
  if (const size_t nul = text.find('\0'); nul != std::string_view::npos) {
    return "holds a NUL character at byte " + std::to_string(nul);
  }
  if (const auto bad = FirstInvalidUtf8(text)) {
    char hex[8];
    std::snprintf(hex, sizeof hex, "0x%02x", static_cast<uint8_t>(text[*bad]));
    return std::string("is not UTF-8: byte ") + hex + " at offset " + std::to_string(*bad);
  }
  return std::nullopt;
}

std::string Printable(std::string_view text, size_t max_bytes) {
  std::string out = "'";
  size_t i = 0;
  while (i < text.size() && i < max_bytes) {
    size_t maximal = 0;
    const size_t n = SequenceAt(text, i, &maximal);
    const auto b = static_cast<uint8_t>(text[i]);
    if (n == 0 || b < 0x20 || b == 0x7f || b == '\'' || b == '\\') {
      char hex[8];
      std::snprintf(hex, sizeof hex, "\\x%02x", b);
      out += hex;
      ++i;
    } else {
      out.append(text, i, n);
      i += n;
    }
  }
  if (i < text.size()) out += "...";
  return out + "'";
}

}  // namespace himm
