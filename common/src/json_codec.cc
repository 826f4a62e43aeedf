#include "himm/common/json_codec.h"

namespace himm {

using nlohmann::json;

json ToJson(const Eigen::Vector3d& v) { return json::array({v.x(), v.y(), v.z()}); }

json ToJson(const Pose& p) {
  const auto& q = p.orientation;
  return {{"position", ToJson(p.position)}, {"orientation", {q.x(), q.y(), q.z(), q.w()}}};
}

json ToJson(const Intrinsics& k) {
  return {{"width", k.width}, {"height", k.height}, {"fx", k.fx},
          {"fy", k.fy},       {"cx", k.cx},         {"cy", k.cy}};
}

json SuccessJson(Success s) {
  if (s == Success::kUnknown) return nullptr;
  return s == Success::kYes;
}

json ToJson(const Box3D& b) { return {{"min", ToJson(b.min)}, {"max", ToJson(b.max)}}; }

namespace {

// One field of a field list as JSON: a value as it is, an enum by its name (a success by
// true, false or null), a struct and a list of points by their own renderings.
template <class T>
json FieldJson(const T& value) {
  return value;
}
json FieldJson(TaskKind value) { return ToString(value); }
json FieldJson(Split value) { return ToString(value); }
json FieldJson(Success value) { return SuccessJson(value); }
json FieldJson(const Outcome& value) { return ToJson(value); }
json FieldJson(const std::vector<Eigen::Vector3d>& points) {
  json out = json::array();
  for (const auto& p : points) out.push_back(ToJson(p));
  return out;
}

template <class T>
bool Empty(const T& value) {
  if constexpr (requires { value.empty(); }) {
    return value.empty();
  } else {
    return false;
  }
}

// The fields of `s`'s list that `form` carries (field::kView: also the kFile ones), each at
// its JSON pointer.
template <class S>
json FieldsJson(const S& s, unsigned form) {
  json j = json::object();
  VisitFields(s, [&](const char*, const char* pointer, auto field_forms, const auto& value) {
    const unsigned forms = decltype(field_forms)::value;
    const bool in_form = (forms & form) != 0 || (form == field::kView && (forms & field::kFile));
    if (!in_form || ((forms & field::kOmitEmpty) && Empty(value))) return;
    j[json::json_pointer(pointer)] = FieldJson(value);
  });
  return j;
}

}  // namespace

json ToJson(const Outcome& o) { return FieldsJson(o, field::kFile); }
json ToJson(const Episode& e, unsigned form) { return FieldsJson(e, form); }

std::string DumpJson(const nlohmann::json& j, int indent) {
  return j.dump(indent, ' ', false, nlohmann::json::error_handler_t::replace);
}

}  // namespace himm
