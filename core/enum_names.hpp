#pragma once
// One name table per enum with a text name: the parser (parse_*), the printer (*_name), the CLI's
// choices (enum_names(table) for CLI11's IsMember) and the help all read the same table, so a
// value added to an enum and its table is accepted, printed and offered everywhere at once.
// (The proto enums have their own tables in server/convert.cpp.)
//
// Names are string literals, so EnumName::name.data() is null-terminated.

#include <array>
#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

#include "core/error.hpp"
#include "core/matcher.hpp"
#include "core/srd.hpp"

namespace srd {

template <class E>
struct EnumName {
  E value;
  std::string_view name;
};

inline constexpr std::array<EnumName<MatchMethod>, 3> kMatchMethodNames = {{
    {MatchMethod::kPaper, "paper"},
    {MatchMethod::kExhaustive, "exhaustive"},
    {MatchMethod::kPartial, "partial"},
}};
inline constexpr std::array<EnumName<Chirality>, 3> kChiralityNames = {{
    {Chirality::kSame, "same"},
    {Chirality::kMirror, "mirror"},
    {Chirality::kAny, "any"},
}};
inline constexpr std::array<EnumName<TupleSet>, 2> kTupleSetNames = {{
    {TupleSet::kCyclic, "cyclic"},
    {TupleSet::kAll, "all"},
}};
inline constexpr std::array<EnumName<SrdMetric>, 3> kSrdMetricNames = {{
    {SrdMetric::kL1, "l1"},
    {SrdMetric::kL2, "l2"},
    {SrdMetric::kChiSquared, "chi2"},
}};
// SrdOptions::soft_bins by name (--binning hard|soft).
inline constexpr std::array<EnumName<bool>, 2> kBinningNames = {{
    {false, "hard"},
    {true, "soft"},
}};

// The table's name of `value`; "?" for a value outside it.
template <class E, std::size_t N>
constexpr const char* enum_name(const std::array<EnumName<E>, N>& table, E value) {
  for (const EnumName<E>& entry : table)
    if (entry.value == value) return entry.name.data();
  return "?";
}

// "a, b or c": the valid names, for help texts and error messages.
template <class E, std::size_t N>
std::string enum_choices(const std::array<EnumName<E>, N>& table) {
  std::string out;
  for (std::size_t i = 0; i < N; ++i) {
    if (i > 0) out += i + 1 == N ? " or " : ", ";
    out += table[i].name;
  }
  return out;
}

// The names in table order (CLI::IsMember takes them).
template <class E, std::size_t N>
std::vector<std::string> enum_names(const std::array<EnumName<E>, N>& table) {
  std::vector<std::string> out;
  for (const EnumName<E>& entry : table) out.emplace_back(entry.name);
  return out;
}

// The value named `name`; kInvalidArgument "unknown <what> '<name>' (use a, b or c)" otherwise.
template <class E, std::size_t N>
E parse_enum(const std::array<EnumName<E>, N>& table, std::string_view name, std::string_view what) {
  for (const EnumName<E>& entry : table)
    if (entry.name == name) return entry.value;
  throw invalid_argument("unknown " + std::string(what) + " '" + std::string(name) + "' (use " +
                         enum_choices(table) + ")");
}

// The printers core/matcher.hpp does not declare (it declares parse_match_method,
// match_method_name, parse_chirality, parse_tuple_set and tuple_set_name; all are defined in
// core/enum_names.cpp from the tables above).
const char* chirality_name(Chirality chirality);
bool parse_binning(std::string_view name);  // "soft" → true (SrdOptions::soft_bins), "hard" → false
const char* binning_name(bool soft_bins);

}  // namespace srd
