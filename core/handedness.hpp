#pragma once
// What Retrieve's chirality means (docs/design.md §3 retrieval): with `same`, the shapes decided to
// have the query's handedness come first, ordered by similarity, then the rest, least surely
// decided first (ascending chirality_margin, then similarity); with `mirror`, those decided to have
// the opposite handedness first, likewise; with `any`, similarity alone. The decision is the
// matcher's (MatchResult: chosen_candidate().mirrored, chirality_margin, from a chirality kAny
// match). Why the rest by margin: a shape decided against the wanted handedness by a small margin
// is the likeliest of them to have it after all, and a surely decided one (an exact mirror, margin
// near 1) is the least; ordering them by similarity would put the query's own mirror, the most
// similar shape there is, first among them (docs/chirality.md "The rest by margin").

#include <vector>

#include "core/assignment_cost.hpp"

namespace srd {

// Positions into `mirrored` / `score` / `margin` (equal sizes) in answer order: the group `wanted`
// asks for first by ascending score, then the rest by ascending margin (NaN: undecided, as 0),
// ties by score; remaining ties by position. A NaN score ranks as +inf. `margin` is not read for
// kAny. Throws kInvalidArgument for unequal sizes or an out-of-range `wanted`.
std::vector<int> handedness_order(const std::vector<bool>& mirrored, const std::vector<double>& score,
                                  const std::vector<double>& margin, Chirality wanted);

}  // namespace srd
