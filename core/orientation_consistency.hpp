#pragma once
// The flip detector (docs/design.md §4.2): how far a map preserves the surfaces' orientation,
// judged by the tuples' signed angle fields carried through it.
//
// At a point x, a tuple's field z(x) = (u·v, n·(u × v)) = |u||v| e^{iθ} (core/orientation.hpp).
// A map f that preserves orientation keeps θ: θ_t(f(x)) ≈ θ_s(x), for the tuple's image under the
// extreme assignment. A map that reverses it — a left-right flip between two same-handed bodies
// is close to the body's reflection — negates it: θ_t(f(x)) ≈ −θ_s(x), whatever the extreme
// assignment, since the reflection carries the harmonic fields with it and only the normal's side
// changes. Of cos(θ_s − θ_t) = cos θ_s cos θ_t + sin θ_s sin θ_t, only the sine part tells the two
// apart, so the detector is the weighted correlation of the signed parts,
//   ρ = Σ Im z_s(x) · Im z_t(f(x)) / Σ |Im z_s(x)| |Im z_t(f(x))|   in [−1, 1],
// over the source's sparse points x and both fields of every tuple (TupleSet::kAll) of the
// assigned extremes, and orientation_consistency = (1 + ρ) / 2 in [0, 1]: 1 keeps every sign,
// 0 reverses every one, 1/2 is a map that carries no orientation (a random one). For a mirror
// match (chirality mirror, or any with the mirrored comparison chosen) the expected sign is the
// reversed one, so ρ is negated there.

#include <limits>
#include <vector>

#include "core/features.hpp"
#include "core/matcher.hpp"

namespace srd {

struct OrientationConsistency {
  double consistency = std::numeric_limits<double>::quiet_NaN();  // (1 + ρ) / 2; NaN: not measured
  double signed_correlation = std::numeric_limits<double>::quiet_NaN();  // ρ (before the mirror negation)
  double agreement = std::numeric_limits<double>::quiet_NaN();  // Σ Re(z_s z̄_t) / Σ |z_s||z_t|: cos(θ_s − θ_t)
  int points = 0;  // source sparse points counted
  int fields = 0;  // fields per point (2 per tuple)
};

// The detector on a sparse map: `sparse_target[i]` the target sparse position of source sparse
// point i, `assignment` per source extreme its target extreme or −1, `reversed` when the map is
// meant to reverse orientation (a mirror match). Not measured (NaN) without both features' sparse
// gradients or with fewer than 4 assigned extremes. Throws kInvalidArgument for maps or
// assignments of the wrong size or out of range.
OrientationConsistency sparse_orientation_consistency(const ShapeFeatures& source, const ShapeFeatures& target,
                                                      const std::vector<int>& assignment,
                                                      const std::vector<int>& sparse_target, bool reversed = false);

// The detector on a dense map (`dense[v]`: the target vertex of source prepared vertex v): each
// source sparse point's image stands for the target sparse point geodesically nearest it (the
// target's dense data, nearest_sparse). Not measured without the target's dense data.
OrientationConsistency dense_orientation_consistency(const ShapeFeatures& source, const ShapeFeatures& target,
                                                     const std::vector<int>& assignment, const std::vector<int>& dense,
                                                     bool reversed = false);

// The detector on a match: its dense map when it has one, else its sparse map, with its extreme
// assignment; reversed for a mirror match. MatchResult::orientation_consistency is its
// `consistency`.
OrientationConsistency match_orientation_consistency(const ShapeFeatures& source, const ShapeFeatures& target,
                                                     const MatchResult& match, Chirality chirality);

}  // namespace srd
