#pragma once

// How many members an aggregate has, counted by the compiler: the most initialisers its
// braces take. A list that names a struct's fields once more (a JSON mapping, a field list)
// static_asserts its length against it, so that a member added to the struct and not to the
// list fails the build instead of being dropped silently.

#include <cstddef>

namespace himm {

namespace internal {
struct AnyMember {
  template <class T>
  operator T() const;  // NOLINT(google-explicit-constructor): declared only, never called
};
}  // namespace internal

template <class T, class... Taken>
constexpr size_t MemberCount() {
  if constexpr (requires { T{Taken{}..., internal::AnyMember{}}; }) {
    return MemberCount<T, Taken..., internal::AnyMember>();
  } else {
    return sizeof...(Taken);
  }
}

}  // namespace himm
