#pragma once

// One value to its message member and back, whatever its type: the step the codecs of
// field lists (Episode's and Outcome's in convert.cc, the services' HIMM_WIRE_FIELDS in
// codecs.cc) take for every field.
//
// To the wire, a value goes
//   as it is when the member has its type (a cast between number types);
//   by its name when it is an enum (an empty optional enum is "");
//   as a sequence of at most one element when it is an optional;
//   element by element when it is a list;
//   field by field when its type has a HIMM_WIRE_FIELDS list;
//   else through its ToWire and FromWire overloads (himm/wire/convert.h).
// From the wire it comes back the same way, under the protocol's rule that a member left 0
// or empty keeps the domain struct's default (booleans are taken as they are). A value
// that cannot be read fails with the member's name.

#include <optional>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "himm/common/status.h"
#include "himm/common/types.h"
#include "himm/wire/convert.h"

namespace himm::wire::fields {

template <class T>
inline constexpr bool kIsOptional = false;
template <class T>
inline constexpr bool kIsOptional<std::optional<T>> = true;
template <class T>
inline constexpr bool kIsVector = false;
template <class T, class A>
inline constexpr bool kIsVector<std::vector<T, A>> = true;
template <class T>
inline constexpr bool kAlwaysFalse = false;

// `part` of `whole`, moved when `whole` is an rvalue (a member read by value stays one).
template <class Whole, class Part>
decltype(auto) PartOf(Part&& part) {
  if constexpr (std::is_lvalue_reference_v<Whole> || !std::is_lvalue_reference_v<Part>) {
    return std::forward<Part>(part);
  } else {
    return std::move(part);
  }
}

// The enums the messages carry by name.
inline Status ParseName(const std::string& name, TaskKind& value) {
  HIMM_ASSIGN_OR_RETURN(value, ParseTaskKind(name));
  return Status::Ok();
}
inline Status ParseName(const std::string& name, Success& value) {
  HIMM_ASSIGN_OR_RETURN(value, ParseSuccess(name));
  return Status::Ok();
}
inline Status ParseName(const std::string& name, Split& value) {
  HIMM_ASSIGN_OR_RETURN(value, ParseSplit(name));
  return Status::Ok();
}
inline Status ParseName(const std::string& name, ObjectState& value) {
  HIMM_ASSIGN_OR_RETURN(value, ParseObjectState(name));
  return Status::Ok();
}

// A message type whose FromWire overload (himm/wire/convert.h) reads exactly T.
template <class M, class T>
concept ReadsAs = requires {
  typename detail::FromWireOf<M>::type;
}
&&std::is_same_v<typename detail::FromWireOf<M>::type, T>;

template <class T>
concept WireFields = requires(T& t) {
  VisitWireFields(t, [](const char*, auto&, auto) {});
};

template <class T, class W>
void ToMember(T&& value, W& wire);
template <class W, class T>
Status FromMember(W&& wire, T& value);

// A struct with a HIMM_WIRE_FIELDS list to its message, and back.
template <class T, class W>
void StructToWire(T&& value, W& msg) {
  VisitWireFields(value, [&msg](const char*, auto& member, auto wire) {
    ToMember(PartOf<T>(member), wire(msg));
  });
}
template <class W, class T>
Status StructFromWire(W&& msg, T& value) {
  Status st;
  VisitWireFields(value, [&msg, &st](const char* name, auto& member, auto wire) {
    if (st.ok()) st = FromMember(PartOf<W>(wire(msg)), member).WithContext(name);
  });
  return st;
}

template <class T, class W>
void ToMember(T&& value, W& wire) {
  using V = std::remove_cvref_t<T>;
  if constexpr (std::is_same_v<V, W>) {
    wire = std::forward<T>(value);
  } else if constexpr (std::is_arithmetic_v<V> && std::is_arithmetic_v<W>) {
    wire = static_cast<W>(value);
  } else if constexpr (std::is_enum_v<V>) {
    wire = std::string(ToString(value));
  } else if constexpr (kIsOptional<V> && std::is_same_v<W, std::string>) {
    wire = value ? std::string(ToString(*value)) : std::string();
  } else if constexpr (kIsOptional<V>) {
    wire.clear();
    if (value) ToMember(PartOf<T>(*value), wire.emplace_back());
  } else if constexpr (kIsVector<V>) {
    wire.clear();
    wire.resize(value.size());
    for (size_t i = 0; i < value.size(); ++i) ToMember(PartOf<T>(value[i]), wire[i]);
  } else if constexpr (WireFields<V>) {
    StructToWire(std::forward<T>(value), wire);
  } else {
    ToWire(value, &wire);
  }
}

template <class W, class T>
Status FromMember(W&& wire, T& value) {
  using M = std::remove_cvref_t<W>;
  if constexpr (std::is_same_v<M, T> && std::is_same_v<T, bool>) {
    value = wire;
  } else if constexpr (std::is_same_v<M, T>) {
    if (!(wire == M{})) value = std::forward<W>(wire);
  } else if constexpr (std::is_arithmetic_v<M> && std::is_arithmetic_v<T>) {
    if (wire != M{}) value = static_cast<T>(wire);
  } else if constexpr (std::is_enum_v<T>) {
    if (!wire.empty()) return ParseName(wire, value);
  } else if constexpr (kIsOptional<T> && std::is_same_v<M, std::string>) {
    if (!wire.empty()) {
      typename T::value_type v{};
      HIMM_RETURN_IF_ERROR(ParseName(wire, v));
      value = v;
    }
  } else if constexpr (kIsOptional<T>) {
    if (!wire.empty()) {
      typename T::value_type v{};
      HIMM_RETURN_IF_ERROR(FromMember(PartOf<W>(wire.front()), v));
      value = std::move(v);
    }
  } else if constexpr (kIsVector<T>) {
    value.clear();
    value.reserve(wire.size());
    for (size_t i = 0; i < wire.size(); ++i) {
      typename T::value_type v{};
      HIMM_RETURN_IF_ERROR(
          FromMember(PartOf<W>(wire[i]), v).WithContext("[" + std::to_string(i) + "]"));
      value.push_back(std::move(v));
    }
  } else if constexpr (WireFields<T>) {
    return StructFromWire(std::forward<W>(wire), value);
  } else if constexpr (ReadsAs<M, T>) {
    auto read = FromWire(std::as_const(wire));
    if constexpr (std::is_same_v<decltype(read), T>) {
      value = std::move(read);
    } else {
      HIMM_ASSIGN_OR_RETURN(value, std::move(read));
    }
  } else {
    static_assert(kAlwaysFalse<T>, "no conversion of this message member to its field");
  }
  return Status::Ok();
}

}  // namespace himm::wire::fields
