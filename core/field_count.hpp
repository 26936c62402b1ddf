#pragma once
// field_count<T>(): the number of direct members of an aggregate T, at compile time, for
// static_asserts that fail when a field is added to one struct and not to the code that must
// follow it (FeatureParameters and the options it is derived from, its proto conversion).
//
// How: T{AnyField{}, ..., AnyField{}} with one initializer per member compiles, one more does not.
// AnyField converts to any type, so a member that is itself an aggregate (FeatureOptions::spectrum)
// takes one AnyField whole instead of brace elision spreading the initializers over its members
// ([dcl.init.aggr]: an expression convertible to the member's type initializes it). Unlike a
// sizeof check it sees a field that fits into padding (a bool after an int), and unlike a
// hand-kept list it needs no maintenance but the expected numbers. Only for aggregates whose
// members are constructible from one value (no C arrays, no references): true of the options.

#include <cstddef>

namespace srd {
namespace detail {

struct AnyField {
  template <class T>
  constexpr operator T() const noexcept;  // never called: only in unevaluated requires-expressions
};

template <class T, class... Fields>
constexpr std::size_t field_count_from() {
  if constexpr (requires { T{Fields{}..., AnyField{}}; })
    return field_count_from<T, Fields..., AnyField>();
  else
    return sizeof...(Fields);
}

}  // namespace detail

template <class T>
constexpr std::size_t field_count() {
  return detail::field_count_from<T>();
}

}  // namespace srd
