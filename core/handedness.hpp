#pragma once
// What Retrieve's chirality means (docs/design.md §3 retrieval): with `same`, the shapes decided to
// have the query's handedness come first, ordered by similarity, then the rest, also by
// similarity; with `mirror`, those decided to have the opposite handedness first; with `any`,
// similarity alone. The decision is the matcher's (MatchResult: chosen_candidate().mirrored,
// chirality_margin, from a chirality kAny match).

#include <vector>

#include "core/assignment_cost.hpp"

namespace srd {

// Positions into `mirrored` / `score` (equal sizes) in answer order: the group `wanted` asks for
// first, each group by ascending score, ties by position. Throws kInvalidArgument for unequal sizes
// or an out-of-range `wanted`.
std::vector<int> handedness_order(const std::vector<bool>& mirrored, const std::vector<double>& score, Chirality wanted);

}  // namespace srd
