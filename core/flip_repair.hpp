#pragma once
// The flip repair (docs/design.md §4.2): when the detector (core/orientation_consistency.hpp)
// flags a match as orientation-reversing, try the symmetric alternatives the matcher already
// has — the other extreme assignments the sign search's embedding candidates give, lowest C(π)
// first (the left-right swap of a near-symmetric body is among them: one embedding sign), the
// partial search's assignment, and any given ones (a collection's compositions) — each matched
// with that assignment, and keep the one the detector finds most consistent.

#include <string>
#include <vector>

#include "core/features.hpp"
#include "core/matcher.hpp"

namespace srd {

struct FlipRepairOptions {
  // A match is flagged when its orientation_consistency is below this (or not measured: NaN
  // never flags). 0.5 is the detector's own midpoint: a map that carries no orientation.
  double threshold = 0.5;
  // How many distinct sign-search assignments (other than the match's) to try, lowest C(π) first.
  int sign_alternatives = 8;
  bool partial = true;  // also the partial search's assignment (when it can run: ≤ its max_points)
  void validate() const;  // throws kInvalidArgument: threshold not finite, sign_alternatives < 0
};

struct RepairCandidate {
  std::string origin;        // "sign_search", "partial", "given"
  int rank = 0;              // sign_search: 0 for the lowest C(π) among the alternatives; else 0
  std::vector<int> assignment;
  MatchResult match;         // the match with this assignment (the options' dense map and ZoomOut)
  double consistency() const { return match.orientation_consistency; }
};

struct FlipRepair {
  MatchResult match;       // the kept match: the direct one, or the chosen candidate's
  bool flagged = false;    // the direct match's consistency was below the threshold
  int kept = -1;           // index into candidates; −1: the direct match stands
  double direct_consistency = 0;
  std::vector<RepairCandidate> candidates;  // tried only when flagged (or when `always_try`)
};

// The candidate that replaces a flagged direct match: the most consistent one (ties: the lower
// index) when it is more consistent than the direct match and not below the threshold; −1 when
// none does or the direct match is not flagged.
int choose_repair(double direct_consistency, const std::vector<double>& candidate_consistency, double threshold);

// The direct match `direct` of source → target (made with `options`), repaired when flagged.
// `given`: further assignments to try (per source extreme its target extreme or −1; at least 4
// assigned). With `always_try` the candidates are made even when the direct match is not
// flagged (for the evaluation's calibration; the choice is the same). Throws what Matcher::match throws.
FlipRepair repair_flips(const ShapeFeatures& source, const ShapeFeatures& target, const MatchOptions& options,
                        MatchResult direct, const std::vector<std::vector<int>>& given = {},
                        const FlipRepairOptions& repair = {}, bool always_try = false);

}  // namespace srd
