#pragma once
// Collection consensus for extreme assignments (map synchronization through third shapes).
//
// A pairwise match s → t can be wrong where every pairwise measure is weak — on SHREC'07 the one
// sitting human, whose front/back asymmetry (all a left/right decision of an orientation-preserving
// map has to go on) is reversed against every standing one, so 13 → 15 and 15 → 6 swap left and
// right (BIM's maps too). Composed through a third shape x of the same collection, s → x → t, the
// same assignment is made of two matches, each of which may be confident where the direct one is
// not. The compositions through every x and the direct assignment vote: the one that agrees with
// the most of them, point for point, replaces the direct assignment when its support is at least
// `margin` times the direct one's.
#include <vector>

#include "core/features.hpp"
#include "core/matcher.hpp"

namespace srd {

// Per source extreme its target extreme through x: second[first[i]], −1 where either is −1.
std::vector<int> compose_assignments(const std::vector<int>& first, const std::vector<int>& second);

// How many source extremes two assignments send to the same target extreme (−1 never agrees).
int assignment_agreement(const std::vector<int>& a, const std::vector<int>& b);

struct ConsensusOptions {
  // The direct assignment gives way only to a candidate with at least this many times its
  // support (SHREC'07 human, hand and armadillo: every margin in [1.2, 1.49) gives the same
  // pairs; the midpoint, docs/results.md change 13).
  double margin = 1.35;
  // A composition votes whatever it assigns, but stands as a candidate only with at least this
  // many assigned points (the SRD needs 4: Matcher::match with a given assignment).
  int min_assigned = 4;
};

struct ConsensusResult {
  std::vector<int> assignment;  // per source extreme its target extreme or −1
  int through = -1;             // −1: the direct assignment stands; else the composition that won
  // Σ over the direct assignment and the compositions of assignment_agreement with them: of the
  // best-supported candidate (whether or not it passed the margin) and of the direct assignment.
  int support = 0, direct_support = 0;
};

// The candidates are the direct assignment and every composition (compositions[x] through the
// x-th third shape; all of the source's size) with at least `min_assigned` points; the
// best-supported one, ties to the direct one and then the lower index. Throws kInvalidArgument
// when the sizes differ.
ConsensusResult consensus_assignment(const std::vector<int>& direct, const std::vector<std::vector<int>>& compositions,
                                     const ConsensusOptions& options = {});

// The match of source and target the consensus decided: with its assignment when a composition
// won, else the matcher's own search (the direct assignment stood).
MatchResult match_as_decided(const Matcher& matcher, const ShapeFeatures& source, const ShapeFeatures& target,
                             const ConsensusResult& consensus);

struct ConsensusMatch {
  MatchResult match;
  ConsensusResult consensus;  // consensus.through indexes `through`
};

// The whole consensus match: the extreme assignments source → target, source → x and x → target
// for every x of `through` (with `options` but no dense map; 2·|through| + 1 matches in
// parallel), their consensus, and the match of source and target with `options` and the
// assignment it keeps. Throws what Matcher::match throws.
ConsensusMatch consensus_match(const ShapeFeatures& source, const ShapeFeatures& target,
                               const std::vector<const ShapeFeatures*>& through, const MatchOptions& options,
                               const ConsensusOptions& consensus = {});

}  // namespace srd
