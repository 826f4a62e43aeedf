#pragma once

// MCAP's field encodings (little-endian integers; strings and byte arrays with a uint32
// length; maps and arrays with a uint32 byte length), as the writer lays them out and the
// reader takes them apart, bounds checked: a field that runs past its record fails the read
// instead of reading past it.

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "himm/bridge/mcap.h"

namespace himm::bridge::mcap {

// Appends fields to a buffer.
class RecordWriter {
 public:
  explicit RecordWriter(std::vector<uint8_t>* out) : out_(out) {}

  void U8(uint8_t v) { out_->push_back(v); }
  void U16(uint16_t v) { Le(v, 2); }
  void U32(uint32_t v) { Le(v, 4); }
  void U64(uint64_t v) { Le(v, 8); }
  void Bytes(std::span<const uint8_t> b) { out_->insert(out_->end(), b.begin(), b.end()); }
  void String(std::string_view s) {
    U32(static_cast<uint32_t>(s.size()));
    out_->insert(out_->end(), s.begin(), s.end());
  }
  // A record whose content `fill` writes.
  template <class F>
  void Record(Op op, F&& fill) {
    const size_t begun = Begin(op);
    fill();
    End(begun);
  }
  // A uint32-length-prefixed map or array whose entries `fill` writes.
  template <class F>
  void Prefixed(F&& fill) {
    const size_t begun = BeginPrefixed();
    fill();
    EndPrefixed(begun);
  }
  // Starts a record; End fills in its content length.
  size_t Begin(Op op) {
    U8(static_cast<uint8_t>(op));
    U64(0);
    return out_->size();
  }
  void End(size_t begun) { Patch64(begun - 8, out_->size() - begun); }
  // Starts a uint32-length-prefixed map or array; EndPrefixed fills in its byte length.
  size_t BeginPrefixed() {
    U32(0);
    return out_->size();
  }
  void EndPrefixed(size_t begun) {
    const uint64_t n = out_->size() - begun;
    for (int i = 0; i < 4; ++i) (*out_)[begun - 4 + i] = static_cast<uint8_t>(n >> (8 * i));
  }

 private:
  void Le(uint64_t v, int n) {
    for (int i = 0; i < n; ++i) out_->push_back(static_cast<uint8_t>(v >> (8 * i)));
  }
  void Patch64(size_t at, uint64_t v) {
    for (int i = 0; i < 8; ++i) (*out_)[at + i] = static_cast<uint8_t>(v >> (8 * i));
  }
  std::vector<uint8_t>* out_;
};

// Takes fields off a record's content; each read is false, reading nothing, when the field
// does not fit in what is left.
class RecordReader {
 public:
  explicit RecordReader(std::span<const uint8_t> in) : in_(in) {}

  bool U8(uint8_t* v) { return Le(v, 1); }
  bool U16(uint16_t* v) { return Le(v, 2); }
  bool U32(uint32_t* v) { return Le(v, 4); }
  bool U64(uint64_t* v) { return Le(v, 8); }
  bool String(std::string* s) {
    std::span<const uint8_t> b;
    if (!Prefixed(&b)) return false;
    s->assign(reinterpret_cast<const char*>(b.data()), b.size());
    return true;
  }
  // A uint32-length-prefixed field (a string's bytes, a map, an array), as a view.
  bool Prefixed(std::span<const uint8_t>* b) {
    uint32_t n = 0;
    if (in_.size() - at_ < 4) return false;
    Le(&n, 4);
    return Take(n, b) || (at_ -= 4, false);
  }
  // A whole record (opcode, length, content): false, reading nothing, when it runs past.
  bool Record(uint8_t* op, std::span<const uint8_t>* content) {
    const size_t at = at_;
    uint64_t length = 0;
    if (U8(op) && U64(&length) && Take(length, content)) return true;
    at_ = at;
    return false;
  }
  bool Take(uint64_t n, std::span<const uint8_t>* b) {
    if (n > in_.size() - at_) return false;
    *b = in_.subspan(at_, static_cast<size_t>(n));
    at_ += static_cast<size_t>(n);
    return true;
  }
  std::span<const uint8_t> Rest() const { return in_.subspan(at_); }
  size_t offset() const { return at_; }
  bool empty() const { return at_ == in_.size(); }

 private:
  template <class T>
  bool Le(T* v, size_t n) {
    if (in_.size() - at_ < n) return false;
    uint64_t x = 0;
    for (size_t i = 0; i < n; ++i) x |= uint64_t{in_[at_ + i]} << (8 * i);
    *v = static_cast<T>(x);
    at_ += n;
    return true;
  }
  std::span<const uint8_t> in_;
  size_t at_ = 0;
};

}  // namespace himm::bridge::mcap
