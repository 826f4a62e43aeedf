#pragma once

// How many members an aggregate has, counted by the compiler: the most initialisers its
// braces take. A list that names a struct's fields once more (a JSON mapping, a field list)
// static_asserts its length against it, so that a member added to the struct and not to the
// list fails the build instead of being dropped silently.

#include <cstddef>

namespace himm {

namespace internal {
// Converts to any member type but Eigen's matrices. Were it convertible to one, an
// std::optional of it would take it through its converting constructor, whose constexpr
// body GCC instantiates, and Eigen's unconstrained constructor fails to compile there;
// this way the optional takes it through the conversion below. (A member that is a matrix
// itself is not counted: no list names a struct with one.)
struct AnyMember {
  template <class T>
  requires(!requires { T::RowsAtCompileTime; }) operator T()
      const;  // NOLINT(google-explicit-constructor): declared only, never called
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
