#include "himm/common/digest.h"

#include <cstring>
#include <fstream>
#include <string_view>
#include <vector>

namespace himm {

uint64_t Fnv1a64(const void* data, size_t n, uint64_t state) {
  const auto* p = static_cast<const uint8_t*>(data);
  for (size_t i = 0; i < n; ++i) {
    state ^= p[i];
    state *= 0x100000001b3ULL;
  }
  return state;
}

Result<uint64_t> FileFnv1a64(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status::NotFound("cannot read " + path);
  std::vector<char> buf(1 << 20);
  uint64_t h = kFnvOffsetBasis;
  while (in) {
    in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
    h = Fnv1a64(buf.data(), static_cast<size_t>(in.gcount()), h);
  }
  return h;
}

namespace {

class Fnv1a {
 public:
  void Bytes(const void* data, size_t n) { h_ = Fnv1a64(data, n, h_); }
  template <typename T>
  void Pod(const T& v) {
    Bytes(&v, sizeof v);
  }
  // Length-prefixed, so that ("ab","c") and ("a","bc") differ.
  void Str(std::string_view s) {
    Pod(static_cast<uint64_t>(s.size()));
    Bytes(s.data(), s.size());
  }
  template <typename T>
  void Vec(const std::vector<T>& v) {
    Pod(static_cast<uint64_t>(v.size()));
    Bytes(v.data(), v.size() * sizeof(T));
  }
  void Point(const Eigen::Vector3d& p) {
    Pod(p.x());
    Pod(p.y());
    Pod(p.z());
  }
  void Emb(const Embedding& e) {
    Str(e.space);
    Vec(e.values);
  }
  uint64_t value() const { return h_; }

 private:
  uint64_t h_ = kFnvOffsetBasis;
};

}  // namespace

uint64_t ContentDigest(const Observation& o) {
  Fnv1a h;
  h.Str(o.episode_id);
  h.Pod(o.step);
  h.Pod(o.stamp_ns);
  h.Point(o.pose.position);
  h.Pod(o.pose.orientation.coeffs().x());
  h.Pod(o.pose.orientation.coeffs().y());
  h.Pod(o.pose.orientation.coeffs().z());
  h.Pod(o.pose.orientation.coeffs().w());
  const Intrinsics& k = o.intrinsics;
  h.Pod(k.width);
  h.Pod(k.height);
  h.Pod(k.fx);
  h.Pod(k.fy);
  h.Pod(k.cx);
  h.Pod(k.cy);
  h.Pod(o.rgb.encoding);
  h.Vec(o.rgb.data);
  h.Pod(o.depth.encoding);
  h.Vec(o.depth.data);
  h.Emb(o.global_embedding);
  h.Pod(static_cast<uint64_t>(o.regions.size()));
  for (const Region& r : o.regions) {
    h.Str(r.label);
    h.Pod(r.score);
    h.Pod(r.box.x);
    h.Pod(r.box.y);
    h.Pod(r.box.width);
    h.Pod(r.box.height);
    h.Vec(r.mask_png);
    h.Pod(r.box_3d.has_value());
    if (r.box_3d) {
      h.Point(r.box_3d->min);
      h.Point(r.box_3d->max);
    }
    h.Emb(r.embedding);
  }
  h.Pod(o.cognitive_state);
  h.Str(o.decision_log);
  return h.value();
}

namespace {

// One field of a field list into the digest: text length-prefixed, numbers, flags and enums
// by their bytes, a list of points by its size and its points.
void HashField(Fnv1a& h, const std::string& value) { h.Str(value); }
void HashField(Fnv1a& h, const std::vector<Eigen::Vector3d>& points) {
  h.Pod(static_cast<uint64_t>(points.size()));
  for (const auto& p : points) h.Point(p);
}
template <class T>
void HashField(Fnv1a& h, const T& value) {
  static_assert(std::is_arithmetic_v<T> || std::is_enum_v<T>, "a field type without a hash");
  h.Pod(value);
}

// The kDigest fields of `s`'s list in its order; a kOmitEmpty one only when set, as
// "name:value", so that records made before it existed keep their digests.
template <class S>
uint64_t FieldsDigest(const S& s) {
  Fnv1a h;
  VisitFields(s, [&](const char* name, const char*, auto forms, const auto& value) {
    constexpr unsigned kForms = decltype(forms)::value;
    if constexpr ((kForms & field::kDigest) == 0) {
      return;
    } else if constexpr ((kForms & field::kOmitEmpty) != 0) {
      if (!value.empty()) h.Str(std::string(name) + ":" + value);
    } else {
      HashField(h, value);
    }
  });
  return h.value();
}

}  // namespace

uint64_t ContentDigest(const Episode& e) { return FieldsDigest(e); }
uint64_t ContentDigest(const Outcome& o) { return FieldsDigest(o); }

}  // namespace himm
