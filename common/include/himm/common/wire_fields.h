#pragma once

// HIMM_WIRE_FIELDS(Type, member...): a service struct's fields, each named once, for the
// codecs that move it to and from its DDS message member by member (himm/common/
// services.h, Flat specs). It defines
//   VisitWireFields(s, visit)   visit(name, s.member, wire) for each member in order, where
//                               wire(msg) is the message's member of that name;
// and fails the build when Type has a member the list leaves out (field_count.h).

#include <type_traits>

#include "himm/common/field_count.h"

// HIMM_FOR_EACH(macro, a, b, ...) is macro(a) macro(b) ...: each HIMM_EXPAND level rescans
// its argument, and every rescan takes one more element (up to 256).
#define HIMM_PARENS ()
#define HIMM_EXPAND(...) HIMM_EXPAND4(HIMM_EXPAND4(HIMM_EXPAND4(HIMM_EXPAND4(__VA_ARGS__))))
#define HIMM_EXPAND4(...) HIMM_EXPAND3(HIMM_EXPAND3(HIMM_EXPAND3(HIMM_EXPAND3(__VA_ARGS__))))
#define HIMM_EXPAND3(...) HIMM_EXPAND2(HIMM_EXPAND2(HIMM_EXPAND2(HIMM_EXPAND2(__VA_ARGS__))))
#define HIMM_EXPAND2(...) HIMM_EXPAND1(HIMM_EXPAND1(HIMM_EXPAND1(HIMM_EXPAND1(__VA_ARGS__))))
#define HIMM_EXPAND1(...) __VA_ARGS__
#define HIMM_FOR_EACH(macro, ...) __VA_OPT__(HIMM_EXPAND(HIMM_FOR_EACH_STEP(macro, __VA_ARGS__)))
#define HIMM_FOR_EACH_STEP(macro, first, ...) \
  macro(first) __VA_OPT__(HIMM_FOR_EACH_AGAIN HIMM_PARENS(macro, __VA_ARGS__))
#define HIMM_FOR_EACH_AGAIN() HIMM_FOR_EACH_STEP

#define HIMM_WIRE_FIELD_VISIT(member) \
  visit(#member, s.member, [](auto& msg) -> decltype(auto) { return msg.member(); });
#define HIMM_WIRE_FIELD_COUNT(member) +1

#define HIMM_WIRE_FIELDS(Type, ...)                                                               \
  template <class S, class Visit>                                                                 \
  requires std::is_same_v<std::remove_const_t<S>, Type>                                           \
  void VisitWireFields(S& s, Visit&& visit) { HIMM_FOR_EACH(HIMM_WIRE_FIELD_VISIT, __VA_ARGS__) } \
  static_assert(                                                                                  \
      ::himm::MemberCount<Type>() == 0 HIMM_FOR_EACH(HIMM_WIRE_FIELD_COUNT, __VA_ARGS__),         \
      #Type " has a member its HIMM_WIRE_FIELDS list leaves out");
